# Rule: the store package's front door. Callers pick a backend with open_store() and
# then talk only to the WorldStore protocol (base.py).
"""World stores: ``MemoryStore`` (in-process) and ``DurableStore`` (on disk)."""

from __future__ import annotations

import pathlib

from wm_server.store.base import WorldStore
from wm_server.store.durable import DurableStore
from wm_server.store.memory import MemoryStore

__all__ = ["DurableStore", "MemoryStore", "WorldStore", "open_store"]


def open_store(data_dir: pathlib.Path | None, *, durability: str = "process",
               background_cpus: frozenset[int] | None = None) -> WorldStore:
    """A MemoryStore if ``data_dir`` is None, else the DurableStore in that directory
    (``durability``: ``process`` or ``power``; ``background_cpus``: where its background
    threads run, None for every CPU; see ``DurableStore``)."""
    if data_dir is None:
        return MemoryStore()
    return DurableStore(data_dir, durability=durability, background_cpus=background_cpus)
