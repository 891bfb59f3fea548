# Rule: the launcher's state file is written whole and atomically (temp file + rename),
# so `auvwm team status` and tests never read half a file.
"""The ``team.json`` state file of ``auvwm team up``."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any


def write_state(path: Path, state: dict[str, Any]) -> None:
    """Replace ``path`` with ``state`` as JSON, atomically."""
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(state, indent=1), encoding="utf-8")
    os.replace(tmp, path)


def read_state(path: Path) -> dict[str, Any]:
    """Load a state file written by a running (or finished) ``auvwm team up``."""
    state: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    return state
