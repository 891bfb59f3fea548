# Rule: the in-memory WorldStore, built for the simulator's speed. Plain dict indexes
# answer every look-up; the RDF form exists only for SPARQL, built lazily from the same
# mapping as the durable store and extended incrementally after adds.
"""MemoryStore: a fast, non-durable WorldStore."""

from __future__ import annotations

import math
import threading
from bisect import bisect_left
from collections.abc import Iterable, Iterator
from typing import Any

from pyoxigraph import DefaultGraph, Quad, Store

from wm_client.model import PropertyValue
from wm_client.vocabulary import CLASS_NAMES, subclasses
from wm_server.store import rdf_mapping as rdf
from wm_server.store.sparql import run_query

_Key = tuple[float, str, int]


class _History:
    """Values of one Attribute sorted by (timestamp_s, source, seq)."""

    __slots__ = ("keys", "values")

    def __init__(self) -> None:
        self.keys: list[_Key] = []
        self.values: list[PropertyValue] = []

    def insert(self, pv: PropertyValue) -> None:
        key = (pv.timestamp_s, pv.source, pv.seq)
        if not self.keys or key > self.keys[-1]:
            self.keys.append(key)
            self.values.append(pv)
            return
        index = bisect_left(self.keys, key)
        self.keys.insert(index, key)
        self.values.insert(index, pv)

    def latest(self) -> PropertyValue:
        return self.values[-1]

    def between(self, start_s: float | None, end_s: float | None) -> list[PropertyValue]:
        lo = 0 if start_s is None else bisect_left(self.keys, (start_s,))
        if end_s is None:
            return self.values[lo:]
        hi = bisect_left(self.keys, (math.nextafter(end_s, math.inf),))
        return self.values[lo:hi]


class MemoryStore:
    """A WorldStore held in dicts; ``size_bytes()`` is 0 and ``close()`` drops nothing."""

    def __init__(self) -> None:
        self._lock = threading.RLock()
        self._facts: dict[tuple[str, int], PropertyValue] = {}
        self._history: dict[str, dict[str, _History]] = {}
        self._max_seq: dict[str, int] = {}
        self._class_of: dict[str, str] = {}
        self._members: dict[str, set[str]] = {}
        self._rdf: Store | None = None
        self._pending: list[PropertyValue] = []
        self._closed = False

    # -- writes -------------------------------------------------------------------

    def add(self, values: Iterable[PropertyValue]) -> int:
        """Store the values not yet held (by (source, seq)); returns how many were new."""
        new = 0
        with self._lock:
            self._check_open()
            for pv in values:
                fact = (pv.source, pv.seq)
                if fact in self._facts:
                    continue
                self._facts[fact] = pv
                new += 1
                by_prop = self._history.get(pv.entity)
                if by_prop is None:
                    by_prop = self._history[pv.entity] = {}
                hist = by_prop.get(pv.prop)
                if hist is None:
                    hist = by_prop[pv.prop] = _History()
                hist.insert(pv)
                if pv.seq > self._max_seq.get(pv.source, 0):
                    self._max_seq[pv.source] = pv.seq
                if pv.prop == "type":
                    self._update_class(pv.entity, hist.latest())
                if self._rdf is not None:
                    self._pending.append(pv)
        return new

    def _update_class(self, entity: str, latest: PropertyValue) -> None:
        cls = latest.value
        if not isinstance(cls, str):
            return
        old = self._class_of.get(entity)
        if old == cls:
            return
        if old is not None:
            self._members[old].discard(entity)
        self._class_of[entity] = cls
        self._members.setdefault(cls, set()).add(entity)

    # -- reads --------------------------------------------------------------------

    def contains(self, source: str, seq: int) -> bool:
        """True if the PropertyValue (source, seq) is stored."""
        return (source, seq) in self._facts

    def latest(self, entity: str, prop: str) -> PropertyValue | None:
        """Newest value of the Attribute by (timestamp_s, source, seq)."""
        by_prop = self._history.get(entity)
        if by_prop is None:
            return None
        hist = by_prop.get(prop)
        return None if hist is None else hist.values[-1]

    def history(
        self, entity: str, prop: str, start_s: float | None = None, end_s: float | None = None
    ) -> list[PropertyValue]:
        """Values of the Attribute with ``start_s <= timestamp_s <= end_s``, oldest first."""
        by_prop = self._history.get(entity)
        hist = None if by_prop is None else by_prop.get(prop)
        if hist is None:
            return []
        with self._lock:
            return hist.between(start_s, end_s)

    def entity_class(self, entity: str) -> str | None:
        """The entity's most specific class (latest ``type`` value), if known."""
        return self._class_of.get(entity)

    def entities_of(self, cls: str) -> list[str]:
        """Ids of entities whose class is ``cls`` or a subclass, sorted."""
        names = subclasses(cls) if cls in CLASS_NAMES else (cls,)
        found: set[str] = set()
        with self._lock:
            for name in names:
                found.update(self._members.get(name, ()))
        return sorted(found)

    def latest_of_entity(self, entity: str) -> dict[str, PropertyValue]:
        """Latest value of each property of ``entity``."""
        with self._lock:
            by_prop = self._history.get(entity, {})
            return {prop: hist.values[-1] for prop, hist in by_prop.items()}

    def max_seq(self, source: str) -> int:
        """Highest seq stored from ``source`` (0 if none)."""
        return self._max_seq.get(source, 0)

    def iter_all(self) -> Iterator[PropertyValue]:
        """Every stored PropertyValue (a snapshot taken at the call)."""
        with self._lock:
            snapshot = list(self._facts.values())
        return iter(snapshot)

    def count(self) -> int:
        """How many PropertyValues are stored."""
        return len(self._facts)

    def sparql(self, query: str) -> list[dict[str, Any]]:
        """Read-only SELECT/ASK over the RDF form (see ``wm_server.store.sparql``)."""
        with self._lock:
            self._check_open()
            return run_query(self._rdf_store(), query)

    def _rdf_store(self) -> Store:
        """The pyoxigraph mirror, built on first use and brought up to date."""
        if self._rdf is None:
            self._rdf = Store()
            self._pending = list(self._facts.values())
        if self._pending:
            quads: list[Quad] = []
            touched: dict[tuple[str, str], None] = {}
            for pv in self._pending:
                quads.extend(rdf.pv_quads(pv))
                key = (pv.entity, pv.prop)
                if key not in touched:
                    touched[key] = None
                    quads.extend(rdf.attribute_quads(pv.entity, pv.prop))
            store = self._rdf
            stale: list[Quad] = []
            for entity, prop in touched:
                attr = rdf.attribute_node(entity, prop)
                stale.extend(store.quads_for_pattern(attr, rdf.LATEST_VALUE, None,
                                                     DefaultGraph()))
            for quad in stale:
                store.remove(quad)
            for entity, prop in touched:
                newest = self._history[entity][prop].values[-1]
                quads.append(rdf.latest_quad(newest))
            store.extend(quads)
            self._pending = []
        return self._rdf

    def size_bytes(self) -> int:
        """Always 0: nothing is on disk."""
        return 0

    def close(self) -> None:
        """Release the SPARQL mirror; later writes and queries raise RuntimeError."""
        with self._lock:
            self._closed = True
            self._rdf = None
            self._pending = []

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("the store is closed")
