# Rule: the store package's front door. Callers pick a backend with open_store() and
# then talk only to the WorldStore protocol (base.py).
"""World stores: ``MemoryStore`` (in-process) and the durable on-disk store."""

from __future__ import annotations

from wm_server.store.base import WorldStore
from wm_server.store.memory import MemoryStore

__all__ = ["MemoryStore", "WorldStore"]
