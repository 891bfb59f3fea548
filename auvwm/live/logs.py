# Rule: log output of a local team, one line per write, prefixed by the service name
# like `docker compose up`; many threads write through one lock so lines never interleave.
"""Prefixed, optionally coloured, line output shared by the launcher's threads."""

from __future__ import annotations

import threading
from collections.abc import Iterable
from typing import IO

_COLORS = (36, 33, 32, 35, 34, 31, 96, 93, 92, 95, 94, 91)


class Printer:
    """Writes ``<name> | <line>`` with names padded to the longest one."""

    def __init__(self, out: IO[str], names: Iterable[str], *, color: bool = False) -> None:
        self._out = out
        self._lock = threading.Lock()
        names = list(names)
        self._width = max((len(n) for n in names), default=0)
        self._color = {n: _COLORS[i % len(_COLORS)] for i, n in enumerate(names)} if color else {}

    def line(self, name: str, text: str) -> None:
        """Write one prefixed line and flush."""
        label = name.ljust(self._width)
        if name in self._color:
            label = f"\x1b[{self._color[name]}m{label}\x1b[0m"
        with self._lock:
            try:
                self._out.write(f"{label} | {text}\n")
                self._out.flush()
            except (OSError, ValueError):
                pass  # the terminal went away; keep supervising
