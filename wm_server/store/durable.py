# Rule: the durable WorldStore. Every add() is one pyoxigraph transaction (one SPARQL
# update that inserts the batch's quads, its new latest links and max-seq records and
# deletes the superseded ones), so a crash never leaves a partial PropertyValue and loses
# no acked write. open() still resolves duplicate links, should any exist (newest wins).
"""DurableStore: PropertyValues in a pyoxigraph (RocksDB) store in a directory."""

from __future__ import annotations

import os
import pathlib
import threading
from collections.abc import Iterable, Iterator
from typing import Any

from pyoxigraph import DefaultGraph, Literal, NamedNode, Quad, QuerySolutions, Store

from wm_client.model import PropertyValue
from wm_client.vocabulary import CLASS_NAMES, subclasses
from wm_server.store import rdf_mapping as rdf
from wm_server.store import rdf_text
from wm_server.store.sparql import PREFIXES, run_query

_DEFAULT = DefaultGraph()
_PV_TYPE_COUNT = "SELECT (COUNT(?pv) AS ?n) WHERE { ?pv a ont:PropertyValue }"


class DurableStore:
    """A WorldStore on disk under ``data_dir`` (created if missing).

    Latest values, the class of each entity and the highest seq per source are kept in
    memory (one entry per Attribute/entity/source) and rebuilt at open from the stored
    ``ont:latestValue`` links and ``ont:maxSequence`` records, so opening does not scan
    the history. History and ``contains`` read the RDF store directly.
    """

    def __init__(self, data_dir: pathlib.Path | str) -> None:
        self.data_dir = pathlib.Path(data_dir)
        self.data_dir.mkdir(parents=True, exist_ok=True)
        self._lock = threading.RLock()
        self._store: Store | None = Store(str(self.data_dir / "rdf"))
        self._latest: dict[str, dict[str, PropertyValue]] = {}
        self._max_seq: dict[str, int] = {}
        self._class_of: dict[str, str] = {}
        self._members: dict[str, set[str]] = {}
        self._count: int | None = None
        self._load_indexes()

    # -- opening ------------------------------------------------------------------

    def _load_indexes(self) -> None:
        store = self._db
        links: dict[NamedNode, list[Quad]] = {}
        for quad in store.quads_for_pattern(None, rdf.LATEST_VALUE, None, _DEFAULT):
            if isinstance(quad.subject, NamedNode):
                links.setdefault(quad.subject, []).append(quad)
        stale: list[Quad] = []
        for attr_quads in links.values():
            best: tuple[PropertyValue, Quad] | None = None
            for quad in attr_quads:
                target = quad.object
                value = self._read_pv(target) if isinstance(target, NamedNode) else None
                if value is None:
                    stale.append(quad)
                elif best is None or rdf.sort_key(value) > rdf.sort_key(best[0]):
                    if best is not None:
                        stale.append(best[1])
                    best = (value, quad)
                else:
                    stale.append(quad)
            if best is not None:
                self._set_latest(best[0])
        seqs: dict[str, list[Quad]] = {}
        for quad in store.quads_for_pattern(None, rdf.MAX_SEQUENCE, None, rdf.META_GRAPH):
            if isinstance(quad.subject, NamedNode):
                seqs.setdefault(rdf.source_of(quad.subject), []).append(quad)
        for source, seq_quads in seqs.items():
            ordered = sorted(seq_quads, key=_seq_of)
            self._max_seq[source] = _seq_of(ordered[-1])
            stale.extend(ordered[:-1])
        for quad in stale:
            store.remove(quad)

    # -- writes -------------------------------------------------------------------

    def add(self, values: Iterable[PropertyValue]) -> int:
        """Store the values not yet held, in one transaction; returns how many were new.

        When this returns the batch survives a process crash (not a power loss: the
        commit is not fsync'ed; call :meth:`flush` at checkpoints)."""
        with self._lock:
            store = self._db
            batch: dict[tuple[str, int], PropertyValue] = {}
            for pv in values:
                fact = (pv.source, pv.seq)
                if fact in batch:
                    continue
                # A seq above the source's highest stored one is new without a look-up.
                if pv.seq <= self._max_seq.get(pv.source, 0) and self._contains(
                        store, pv.source, pv.seq):
                    continue
                batch[fact] = pv
            if not batch:
                return 0
            insert: list[str] = []
            newest: dict[tuple[str, str], PropertyValue] = {}
            seqs: dict[str, int] = {}
            for pv in batch.values():
                insert.append(rdf_text.pv_lines(pv))
                key = (pv.entity, pv.prop)
                current = newest.get(key)
                if current is None:
                    current = self._latest.get(pv.entity, {}).get(pv.prop)
                    if current is None:
                        insert.append(rdf_text.attribute_lines(pv.entity, pv.prop))
                if current is None or rdf.sort_key(pv) > rdf.sort_key(current):
                    newest[key] = pv
                elif key not in newest:
                    newest[key] = current
                if pv.seq > seqs.get(pv.source, self._max_seq.get(pv.source, 0)):
                    seqs[pv.source] = pv.seq
            delete: list[str] = []
            for (entity, prop), pv in newest.items():
                old = self._latest.get(entity, {}).get(prop)
                if old is not pv:
                    insert.append(rdf_text.latest_line(pv))
                    if old is not None:
                        delete.append(rdf_text.latest_line(old))
            insert_meta = [rdf_text.max_seq_line(src, seq) for src, seq in seqs.items()]
            delete_meta = [rdf_text.max_seq_line(src, self._max_seq[src])
                           for src in seqs if src in self._max_seq]
            # The one transaction: after it returns the whole batch is stored.
            store.update(rdf_text.batch_update(delete, delete_meta, insert, insert_meta))
            for pv in newest.values():
                self._set_latest(pv)
            self._max_seq.update(seqs)
            if self._count is not None:
                self._count += len(batch)
            return len(batch)

    def _set_latest(self, pv: PropertyValue) -> None:
        self._latest.setdefault(pv.entity, {})[pv.prop] = pv
        if pv.prop == "type" and isinstance(pv.value, str):
            old = self._class_of.get(pv.entity)
            if old != pv.value:
                if old is not None:
                    self._members[old].discard(pv.entity)
                self._class_of[pv.entity] = pv.value
                self._members.setdefault(pv.value, set()).add(pv.entity)

    def flush(self) -> None:
        """Force the written data to disk (a power-loss checkpoint)."""
        with self._lock:
            self._db.flush()

    # -- reads --------------------------------------------------------------------

    @property
    def _db(self) -> Store:
        store = self._store
        if store is None:
            raise RuntimeError(f"the store at {self.data_dir} is closed")
        return store

    @staticmethod
    def _contains(store: Store, source: str, seq: int) -> bool:
        return Quad(rdf.pv_node(source, seq), rdf.RDF_TYPE, rdf.PROPERTY_VALUE, _DEFAULT) in store

    def _read_pv(self, node: NamedNode) -> PropertyValue | None:
        return rdf.pv_from_quads(self._db.quads_for_pattern(node, None, None, _DEFAULT))

    def contains(self, source: str, seq: int) -> bool:
        """True if the PropertyValue (source, seq) is stored."""
        return self._contains(self._db, source, seq)

    def latest(self, entity: str, prop: str) -> PropertyValue | None:
        """Newest value of the Attribute by (timestamp_s, source, seq), from memory."""
        by_prop = self._latest.get(entity)
        return None if by_prop is None else by_prop.get(prop)

    def history(
        self, entity: str, prop: str, start_s: float | None = None, end_s: float | None = None
    ) -> list[PropertyValue]:
        """Values of the Attribute with ``start_s <= timestamp_s <= end_s``, oldest first
        (one SPARQL query; the time filter runs inside the store)."""
        store = self._db
        filters = []
        if start_s is not None:
            filters.append(f'?t >= "{float(start_s)!r}"^^xsd:double')
        if end_s is not None:
            filters.append(f'?t <= "{float(end_s)!r}"^^xsd:double')
        where = f"FILTER({' && '.join(filters)})" if filters else ""
        query = (f"SELECT ?v ?t ?src ?seq WHERE {{ ?pv ont:ofAttribute "
                 f"<{rdf.attribute_node(entity, prop).value}> ; ont:hasValue ?v ; "
                 f"ont:hasTimestamp ?t ; ont:hasSource ?src ; ont:hasSequence ?seq . {where} }}")
        solutions = store.query(query, prefixes=PREFIXES)
        if not isinstance(solutions, QuerySolutions):
            raise RuntimeError("a SELECT query did not return solutions")  # our own bug
        out: list[PropertyValue] = []
        for row in solutions:
            t, src, seq = row[1], row[2], row[3]
            if isinstance(t, Literal) and isinstance(src, NamedNode) and isinstance(seq, Literal):
                out.append(PropertyValue(entity, prop, rdf.term_value(row[0]), float(t.value),
                                         rdf.source_of(src), int(seq.value)))
        out.sort(key=rdf.sort_key)
        return out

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
            return dict(self._latest.get(entity, {}))

    def max_seq(self, source: str) -> int:
        """Highest seq stored from ``source`` (0 if none)."""
        return self._max_seq.get(source, 0)

    def iter_all(self) -> Iterator[PropertyValue]:
        """Every stored PropertyValue, streamed from disk in one scan of the default graph.

        The scan yields each subject's quads together (subject-ordered index); a group
        that is not a complete PropertyValue is looked up directly, so the result does
        not depend on that order.
        """
        store = self._db
        looked_up: set[NamedNode] = set()
        group: list[Quad] = []
        subject: object = None
        for quad in store.quads_for_pattern(None, None, None, _DEFAULT):
            if quad.subject != subject:
                yield from self._decode_group(subject, group, looked_up)
                subject = quad.subject
                group = []
            group.append(quad)
        yield from self._decode_group(subject, group, looked_up)

    def _decode_group(self, subject: object, group: list[Quad],
                      looked_up: set[NamedNode]) -> Iterator[PropertyValue]:
        if not isinstance(subject, NamedNode) or not subject.value.startswith(rdf.PV_PREFIX):
            return
        value = rdf.pv_from_quads(group)
        if value is None and subject not in looked_up:
            looked_up.add(subject)
            value = self._read_pv(subject)
        if value is not None:
            yield value

    def count(self) -> int:
        """How many PropertyValues are stored (counted once, then kept up to date)."""
        with self._lock:
            if self._count is None:
                rows = run_query(self._db, _PV_TYPE_COUNT)
                self._count = int(rows[0]["n"])
            return self._count

    def sparql(self, query: str) -> list[dict[str, Any]]:
        """Read-only SELECT/ASK over the default graph (see ``wm_server.store.sparql``)."""
        return run_query(self._db, query)

    def size_bytes(self) -> int:
        """Bytes of all files under the data directory."""
        total = 0
        for root, _dirs, files in os.walk(self.data_dir):
            for name in files:
                try:
                    total += os.path.getsize(os.path.join(root, name))
                except OSError:
                    continue  # a RocksDB file compacted away while we walked
        return total

    def close(self) -> None:
        """Flush and release the store (and its directory lock); idempotent."""
        with self._lock:
            if self._store is not None:
                self._store.flush()
                self._store = None


def _seq_of(quad: Quad) -> int:
    obj = quad.object
    return int(obj.value) if isinstance(obj, Literal) else 0

