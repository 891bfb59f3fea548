# Rule: a small settings file beside the store survives a crash whole or not at all: it is
# written to a temporary file, fsynced, renamed over the old one, and the directory is
# fsynced, so a reader finds either the previous content or the new one, never a torn mix.
"""Write a small file of a server's data directory atomically and durably."""

from __future__ import annotations

import os
from pathlib import Path


def write_durably(path: Path, text: str) -> None:
    """Replace ``path`` with ``text`` (UTF-8): temp file, fsync, rename, directory fsync."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    with open(tmp, "w", encoding="utf-8") as handle:
        handle.write(text)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)
    fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
