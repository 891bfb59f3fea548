# Rule: packet authentication under the team key. A packet is `body + tag`, where the tag
# is HMAC-SHA256(team_key, body) truncated to TAG_BYTES. Pure functions; the only I/O is
# `load_team_key`, which the daemon calls once at start-up, never the sync core.
"""Team key loading and truncated HMAC-SHA256 packet tags."""

from __future__ import annotations

import hashlib
import hmac
from pathlib import Path

TAG_BYTES = 10
MIN_KEY_BYTES = 16


class TeamKeyError(ValueError):
    """The team key file is missing, unreadable or too short; the message says which."""


def check_team_key(key: bytes) -> bytes:
    """Return ``key`` if it is at least MIN_KEY_BYTES long; raise TeamKeyError otherwise."""
    if not isinstance(key, bytes | bytearray):
        raise TeamKeyError(f"team key must be bytes, not {type(key).__name__}")
    if len(key) < MIN_KEY_BYTES:
        raise TeamKeyError(f"team key has {len(key)} bytes; at least {MIN_KEY_BYTES} are needed")
    return bytes(key)


def load_team_key(path: str | Path) -> bytes:
    """Read the team key from ``path``: hex text (whitespace ignored) or raw bytes.

    The file must hold at least MIN_KEY_BYTES bytes of key. A file whose whole content
    (stripped) is an even number of hex digits is read as hex; anything else as raw bytes.
    Raises TeamKeyError with a clear message otherwise.
    """
    file_path = Path(path)
    try:
        raw = file_path.read_bytes()
    except OSError as exc:
        raise TeamKeyError(f"cannot read team key file {str(file_path)!r}: {exc}") from exc
    text = b"".join(raw.split())
    key = raw
    if text and len(text) % 2 == 0 and all(c in b"0123456789abcdefABCDEF" for c in text):
        key = bytes.fromhex(text.decode("ascii"))
    try:
        return check_team_key(key)
    except TeamKeyError as exc:
        raise TeamKeyError(f"team key file {str(file_path)!r}: {exc}") from None


def packet_tag(key: bytes, body: bytes) -> bytes:
    """The truncated HMAC-SHA256 tag of ``body`` under ``key``."""
    return hmac.new(key, body, hashlib.sha256).digest()[:TAG_BYTES]


def seal(key: bytes, body: bytes) -> bytes:
    """``body`` followed by its tag: the bytes that go on the link."""
    return body + packet_tag(key, body)


def open_sealed(key: bytes, packet: bytes) -> bytes | None:
    """The body of an authentic ``packet``, or None if it is too short or its tag is wrong."""
    if len(packet) <= TAG_BYTES:
        return None
    body, tag = packet[:-TAG_BYTES], packet[-TAG_BYTES:]
    if not hmac.compare_digest(tag, packet_tag(key, body)):
        return None
    return body
