# Rule: the durable store's RDF writer. It turns logged PropertyValues into RDF in large
# rounds: one bulk load of their triples (and new Attribute nodes), then one transaction
# that moves the latest links and max-seq records. A round interrupted by a crash is
# simply done again from the write-ahead log (RDF is a set: re-adding is harmless).
# It also holds the RDF-side reads of the store (history query, full scan).
"""Indexer: writes batches of PropertyValues into the pyoxigraph store and reads them."""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Iterator

from pyoxigraph import DefaultGraph, Literal, NamedNode, Quad, QuerySolutions, RdfFormat, Store

from wm_client.model import PropertyValue
from wm_server.store import rdf_mapping as rdf
from wm_server.store import rdf_text
from wm_server.store.gil_slices import line_reader
from wm_server.store.sparql import PREFIXES
from wm_server.store.wal import Position

ROUND_VALUES = 200_000
"""A round indexes whole logged batches up to about this many values."""
_DEFAULT = DefaultGraph()

Chunk = tuple[Position, list[PropertyValue]]


class Indexer:
    """Writes into ``store``; knows which latest link and max-seq record it holds.

    ``lock`` serialises rounds with readers that need a complete RDF store (SPARQL).
    """

    def __init__(self, store: Store, round_values: int = ROUND_VALUES) -> None:
        self._store: Store | None = store
        self.round_values = round_values
        self.lock = threading.RLock()
        self.linked: dict[tuple[str, str], PropertyValue] = {}
        """The PropertyValue each Attribute's ``ont:latestValue`` link points to."""
        self.recorded_max_seq: dict[str, int] = {}
        """The ``ont:maxSequence`` record stored per source."""
        self.error: BaseException | None = None
        self.rounds = 0

    @property
    def store(self) -> Store:
        """The RDF store (RuntimeError once released)."""
        if self._store is None:
            raise RuntimeError("the indexer's store is released")
        return self._store

    def release(self) -> None:
        """Drop the reference to the store (so closing it releases its lock)."""
        self._store = None

    def take(self, pending: deque[Chunk]) -> list[Chunk]:
        """The oldest pending chunks making up one round (left in ``pending``)."""
        chunks: list[Chunk] = []
        total = 0
        for chunk in pending:
            if chunks and total + len(chunk[1]) > self.round_values:
                break
            chunks.append(chunk)
            total += len(chunk[1])
        return chunks

    def index(self, values: list[PropertyValue]) -> None:
        """Write ``values`` (not yet in the store, or partly after a crash) into RDF."""
        lines: list[str] = []
        newest: dict[tuple[str, str], PropertyValue] = {}
        seqs: dict[str, int] = {}
        linked = self.linked
        for pv in values:
            lines.append(rdf_text.pv_lines(pv))
            key = (pv.entity, pv.prop)
            current = newest.get(key)
            if current is None:
                current = linked.get(key)
                if current is None:
                    lines.append(rdf_text.attribute_lines(pv.entity, pv.prop))
            if current is None or rdf.sort_key(pv) > rdf.sort_key(current):
                newest[key] = pv
            elif key not in newest:
                newest[key] = current
            if pv.seq > seqs.get(pv.source, self.recorded_max_seq.get(pv.source, 0)):
                seqs[pv.source] = pv.seq
        # Not one transaction, but a crash here is repaired by replaying the log at open.
        self.store.bulk_load(line_reader(lines), format=RdfFormat.N_TRIPLES, lenient=True)
        insert: list[str] = []
        delete: list[str] = []
        for key, pv in newest.items():
            old = linked.get(key)
            if old is not pv:
                insert.append(rdf_text.latest_line(pv))
                if old is not None:
                    delete.append(rdf_text.latest_line(old))
        insert_meta = [rdf_text.max_seq_line(src, seq) for src, seq in seqs.items()]
        delete_meta = [rdf_text.max_seq_line(src, self.recorded_max_seq[src])
                       for src in seqs if src in self.recorded_max_seq]
        if insert or insert_meta:
            self.store.update(rdf_text.batch_update(delete, delete_meta, insert, insert_meta))
        linked.update(newest)
        self.recorded_max_seq.update(seqs)
        self.rounds += 1

    def history(self, entity: str, prop: str, start_s: float | None,
                end_s: float | None) -> list[PropertyValue]:
        """The Attribute's values in the store in the closed time range (unsorted)."""
        filters = []
        if start_s is not None:
            filters.append(f'?t >= "{float(start_s)!r}"^^xsd:double')
        if end_s is not None:
            filters.append(f'?t <= "{float(end_s)!r}"^^xsd:double')
        where = f"FILTER({' && '.join(filters)})" if filters else ""
        query = (f"SELECT ?pv ?v ?t WHERE {{ ?pv ont:ofAttribute "
                 f"<{rdf.attribute_node(entity, prop).value}> ; ont:hasValue ?v ; "
                 f"ont:hasTimestamp ?t . {where} }}")
        solutions = self.store.query(query, prefixes=PREFIXES)
        if not isinstance(solutions, QuerySolutions):
            raise RuntimeError("a SELECT query did not return solutions")  # our own bug
        out: list[PropertyValue] = []
        for row in solutions:
            node, t = row[0], row[2]
            if isinstance(node, NamedNode) and isinstance(t, Literal):
                source, seq = rdf.pv_key(node)
                out.append(PropertyValue(entity, prop, rdf.term_value(row[1]), float(t.value),
                                         source, seq))
        return out

    def scan(self) -> Iterator[PropertyValue]:
        """Every PropertyValue in the store, in one scan of the default graph.

        The scan yields each subject's quads together (subject-ordered index); a group
        that is not a complete PropertyValue is looked up directly, so the result does
        not depend on that order.
        """
        looked_up: set[NamedNode] = set()
        group: list[Quad] = []
        subject: object = None
        for quad in self.store.quads_for_pattern(None, None, None, _DEFAULT):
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
        value = rdf.pv_from_quads(subject, group)
        if value is None and subject not in looked_up:
            looked_up.add(subject)
            value = rdf.pv_from_quads(subject, self.store.quads_for_pattern(subject, None, None,
                                                                            _DEFAULT))
        if value is not None:
            yield value
