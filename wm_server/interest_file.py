# Rule: what a vehicle's server asks its peers for outlives the process. The last
# interests its clients declared are kept in the data directory beside the store (written
# atomically, in the local API's request form and checked like a request when read back),
# so a server killed and restarted asks for the same values again at once: its clients
# may not notice the restart, and a server that asks for nothing is sent nothing.
"""The persisted interests of a vehicle's data directory."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from wm_client.interest import Interest
from wm_client.wire import encode_interest
from wm_server.durable_file import read_if_present, write_durably
from wm_server.requests import BadRequest, decode_interest

INTERESTS_FILE = "interests.json"


class InterestFileError(ValueError):
    """The stored interests cannot be read back; the message names the file and why."""


def read_interests(data_dir: Path) -> tuple[Interest, ...] | None:
    """The interests stored in ``data_dir`` (None if none were ever declared there);
    InterestFileError if the file is unreadable or malformed."""
    path = data_dir / INTERESTS_FILE
    text = read_if_present(path, InterestFileError)
    if text is None:
        return None
    try:
        return tuple(decode_interest(json.loads(text)))
    except (ValueError, BadRequest) as exc:
        raise InterestFileError(f"{path} is malformed ({exc})") from None


def write_interests(data_dir: Path, interests: Sequence[Interest]) -> None:
    """Store ``interests`` in ``data_dir``, replacing what was there (atomically)."""
    body = {"interests": [encode_interest(i) for i in interests]}
    write_durably(data_dir / INTERESTS_FILE, json.dumps(body, sort_keys=True) + "\n")
