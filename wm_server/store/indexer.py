# Rule: the durable store's RDF writer. A logged batch is prepared when it is logged, in
# the writer's thread: its N-Triples text and its newest value per Attribute. Indexing
# then works in large rounds that are mostly moving bytes: one bulk load of the prepared
# text, then one transaction that moves the latest links and max-seq records. (Per-value
# Python work in the background indexer held the GIL that every request needs.) A round
# interrupted by a crash is simply done again from the write-ahead log (RDF is a set:
# re-adding is harmless). It also holds the RDF-side reads (history query, full scan).
"""Indexer: writes batches of PropertyValues into the pyoxigraph store and reads them."""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass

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


@dataclass(slots=True)
class PreparedBatch:
    """A logged batch and what indexing it needs, computed once when it is logged."""

    end: Position
    """Where the batch's record ends in the write-ahead log."""
    values: list[PropertyValue]
    lines: list[str]
    """N-Triples of the values, and of the Attribute nodes the batch is the first to need."""
    newest: dict[tuple[str, str], PropertyValue]
    """The newest value of each Attribute among ``values``."""
    max_seq: dict[str, int]
    """The highest seq of each source among ``values``."""


def prepare_batch(end: Position, values: list[PropertyValue],
                  has_attribute: Callable[[str, str], bool]) -> PreparedBatch:
    """``values`` (logged, ending at ``end``) made ready to index. ``has_attribute(entity,
    prop)`` says whether an earlier batch or the RDF store already has the Attribute's
    node (a wrong True would leave it out; a wrong False only repeats its triples)."""
    lines: list[str] = []
    newest: dict[tuple[str, str], PropertyValue] = {}
    max_seq: dict[str, int] = {}
    for pv in values:
        lines.append(rdf_text.pv_lines(pv))
        key = (pv.entity, pv.prop)
        current = newest.get(key)
        if current is None:
            if not has_attribute(pv.entity, pv.prop):
                lines.append(rdf_text.attribute_lines(pv.entity, pv.prop))
            newest[key] = pv
        elif rdf.sort_key(pv) > rdf.sort_key(current):
            newest[key] = pv
        if pv.seq > max_seq.get(pv.source, 0):
            max_seq[pv.source] = pv.seq
    return PreparedBatch(end, values, lines, newest, max_seq)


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

    def take(self, pending: deque[PreparedBatch]) -> list[PreparedBatch]:
        """The oldest pending batches making up one round (left in ``pending``)."""
        batches: list[PreparedBatch] = []
        total = 0
        for batch in pending:
            if batches and total + len(batch.values) > self.round_values:
                break
            batches.append(batch)
            total += len(batch.values)
        return batches

    def index(self, batches: list[PreparedBatch]) -> None:
        """Write ``batches`` (not yet in the store, or partly after a crash) into RDF.

        The Python work here is per Attribute and source of each batch, not per value.
        """
        lines: list[str] = []
        for batch in batches:
            lines.extend(batch.lines)
        linked = self.linked
        newest: dict[tuple[str, str], PropertyValue] = {}
        seqs: dict[str, int] = {}
        for batch in batches:
            for key, pv in batch.newest.items():
                current = newest.get(key) or linked.get(key)
                if current is None or rdf.sort_key(pv) > rdf.sort_key(current):
                    newest[key] = pv
                elif key not in newest:
                    newest[key] = current
            for source, seq in batch.max_seq.items():
                if seq > seqs.get(source, self.recorded_max_seq.get(source, 0)):
                    seqs[source] = seq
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
