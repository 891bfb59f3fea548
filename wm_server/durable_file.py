# Rule: a small settings file beside the store survives a crash whole or not at all: it is
# written to a temporary file, fsynced, renamed over the old one, and the directory is
# fsynced, so a reader finds either the previous content or the new one, never a torn mix.
"""Read, and write atomically and durably, a small file of a server's data directory."""

from __future__ import annotations

import os
from pathlib import Path


def read_if_present(path: Path, error: type[ValueError]) -> str | None:
    """``path``'s text (UTF-8), None if there is no such file; ``error`` naming the file if
    it cannot be read."""
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise error(f"cannot read {path}: {exc}") from None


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
