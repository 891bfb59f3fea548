# Rule: the indexer's bulk work never holds the GIL for long. One C call over a whole
# round (joining, encoding or freeing 200,000 lines or PropertyValues) holds it for
# 1-20 ms, and every request thread waits that long; here each such step is done a
# bounded slice at a time, so other threads get the GIL between slices. N-Triples lines
# are independent, so the reader takes them from the end of the list.
"""Joining, encoding and freeing large lists a bounded slice at a time."""

from __future__ import annotations

import io
from typing import TypeVar

T = TypeVar("T")

LINES_PER_PIECE = 2000
"""Lines joined, encoded and freed per piece (a fraction of a millisecond of work)."""
ITEMS_PER_FREE = 1000
"""Items freed per slice by :func:`free_in_slices` (about 0.1 ms for PropertyValues)."""


def free_in_slices(items: list[T], per_slice: int = ITEMS_PER_FREE) -> None:
    """Empty ``items`` a slice at a time, so that freeing the last references to many
    objects never holds the GIL in one long call."""
    if per_slice < 1:
        raise ValueError(f"per_slice must be >= 1, got {per_slice}")
    while items:
        del items[-per_slice:]


def line_reader(lines: list[str]) -> io.BufferedReader:
    """A buffered binary reader of the UTF-8 ``lines`` in some order, for ``bulk_load``.

    It takes ownership of ``lines``: the list is empty once the reader is exhausted.
    """
    return io.BufferedReader(LineStream(lines), buffer_size=1 << 16)


class LineStream(io.RawIOBase):
    """The UTF-8 bytes of every line of ``lines`` (last piece first), emptying the list."""

    def __init__(self, lines: list[str], lines_per_piece: int = LINES_PER_PIECE) -> None:
        super().__init__()
        if lines_per_piece < 1:
            raise ValueError(f"lines_per_piece must be >= 1, got {lines_per_piece}")
        self._lines = lines
        self._per_piece = lines_per_piece
        self._piece = b""
        self._offset = 0

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: bytearray | memoryview) -> int:  # type: ignore[override]
        """Copy the next bytes into ``buffer``; 0 at the end."""
        while self._offset >= len(self._piece):
            if not self._lines:
                return 0
            start = max(0, len(self._lines) - self._per_piece)
            self._piece = "".join(self._lines[start:]).encode()
            del self._lines[start:]
            self._offset = 0
        view = memoryview(buffer).cast("B")
        n = min(len(view), len(self._piece) - self._offset)
        view[:n] = self._piece[self._offset:self._offset + n]
        self._offset += n
        return n
