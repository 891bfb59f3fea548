# Rule: the one place that writes a vehicle's world model. Every value is checked against
# the vocabulary before it is stored, gets this vehicle's next sequence number, is
# announced to subscribers and handed to the sync core. Bad input is refused with a reason
# (InvalidKnowledge) and never changes what is stored; time comes from the injected clock.
"""WorldModelService: validation, sequence numbers, notifications and link hooks."""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

from wm_client.api import EntityState, LinkBacklog, PeerLiveness
from wm_client.clock import DEFAULT_MAX_FUTURE_S, Clock
from wm_client.interest import Interest, check_interests
from wm_client.model import (
    InvalidKnowledge,
    NewValue,
    PropertyValue,
    check_entity_id,
    check_timestamp,
    check_vehicle_id,
)
from wm_client.vocabulary import (
    PropertyTerm,
    check_class,
    is_subclass,
    is_usable,
    property_term,
)
from wm_server.backpressure import holds_reliable, refusal
from wm_server.liveness import LivenessTracker
from wm_server.notifications import (
    BatchCallback,
    ChangeCallback,
    ChangeFilter,
    NotificationHub,
    Subscription,
)
from wm_server.store.base import WorldStore
from wm_server.store.local_graph import local_nquads, names_local_graph, query_local
from wm_server.sync.api import LinkSync
from wm_server.sync.codec import MAX_INTEREST_BYTES, interests_wire_bytes
from wm_server.sync.wire import MAX_TIME_S
from wm_server.value_checks import FITS, coerce_for, fits, valid_link_value

if TYPE_CHECKING:
    from wm_server.sparql_runner import SparqlRunner

LOG = logging.getLogger("wm_server.service")




def _item(index: int, entity: object, prop: object) -> str:
    return f"values[{index}] ({entity} {prop})"


class WorldModelService:
    """A vehicle's world model: the typed operations of ``WorldModel`` plus link hooks.

    Thread-safe: one lock serialises store access, so the daemon's request worker, the
    link driver and in-process clients may call it from different threads. A value whose
    timestamp lies more than ``max_future_s`` mission seconds after ``clock.now_s()`` is
    refused (None: no limit), so no client can pin an Attribute's latest value.
    """

    def __init__(
        self,
        vehicle: str,
        store: WorldStore,
        *,
        clock: Clock,
        sync: LinkSync | None = None,
        max_request_bytes: int = 1_048_576,
        liveness: LivenessTracker | None = None,
        max_future_s: float | None = DEFAULT_MAX_FUTURE_S,
    ) -> None:
        self.vehicle = check_vehicle_id(vehicle)
        self.max_future_s = max_future_s
        self.store = store
        self.clock = clock
        self.max_request_bytes = max_request_bytes
        self._lock = threading.RLock()
        self._hub = NotificationHub()
        self._next_seq = store.max_seq(vehicle) + 1
        self._started_s = clock.now_s()
        self.sync: LinkSync | None = None
        self.link_packet_bytes: int | None = None
        """The link's packet size, once a sync core is attached with it."""
        self.sparql_runner: SparqlRunner | None = None
        """Where store queries run (the live server's killable worker); None: in-process."""
        self.extra_stats: dict[str, Callable[[], dict[str, Any]]] = {}
        """More ``stats`` sections (name -> provider), e.g. the daemon's request lanes."""
        self.liveness_tracker = liveness
        self._interests: tuple[Interest, ...] = ()
        self.on_interests: Callable[[tuple[Interest, ...]], None] | None = None
        self._interest_generation = 0
        self._interest_save_lock = threading.Lock()
        """Told of every declaration once it is accepted (the daemon persists them)."""
        self.counters: dict[str, int] = {
            "asserted": 0, "link_packets_in": 0, "link_values_new": 0,
            "link_values_rejected": 0, "link_errors": 0, "link_packets_out": 0,
            "asserts_busy": 0,
        }
        self.requests_by_op: dict[str, int] = {}
        self.errors_by_code: dict[str, int] = {}
        if sync is not None:
            self.attach_sync(sync)

    # ----------------------------------------------------------------- sync wiring
    def attach_sync(self, sync: LinkSync, max_packet_bytes: int | None = None) -> None:
        """Connect a sync core (once), tell it everything already stored and the interests
        declared so far (a declaration is never lost for coming before the link).
        ``max_packet_bytes``: the link's packet size; a value that cannot fit in one
        packet is then refused at ``assert`` (no peer could ever receive it)."""
        with self._lock:
            if self.sync is not None:
                raise RuntimeError("a sync core is already attached")
            self.sync = sync
            self.link_packet_bytes = max_packet_bytes
            sync.on_stored(list(self.store.iter_all()), self.clock.now_s())
            if self._interests:
                sync.set_local_interests(list(self._interests), self.clock.now_s())

    @property
    def next_seq(self) -> int:
        """The sequence number the next local value will get."""
        return self._next_seq

    # ----------------------------------------------------------------- writes
    def assert_values(self, values: Sequence[NewValue]) -> list[PropertyValue]:
        """Validate and store ``values`` atomically; return them with source and seq.

        Raises InvalidKnowledge naming the first offending item; then nothing is stored.
        Raises LinkBusy, storing nothing, if the batch holds a RELIABLE value while the
        link's backlog is above its high-water mark (LATEST values are always accepted).
        """
        with self._lock:
            self._refuse_if_busy(values)
            first = self._next_seq
            vehicle = self.vehicle
            batch_classes: dict[str, str] = {}
            stored: list[PropertyValue] = []
            domains: list[str] = []
            terms: dict[str, PropertyTerm] = {}
            entity_ok: set[str] = set()
            now_s = self.clock.now_s()
            future_s = self.max_future_s
            latest_ok_s = None if future_s is None else now_s + future_s
            for index, nv in enumerate(values):
                if type(nv) is not NewValue and not isinstance(nv, NewValue):
                    raise InvalidKnowledge(f"values[{index}] is not a NewValue")
                entity = nv.entity
                prop = nv.prop
                try:
                    if type(entity) is not str or entity not in entity_ok:
                        check_entity_id(entity)
                        entity_ok.add(entity)
                    term = terms.get(prop) if type(prop) is str else None
                    if term is None:
                        term = property_term(prop)
                        terms[prop] = term
                    value = coerce_for(nv.value, term)
                    timestamp_s = nv.timestamp_s
                    if type(timestamp_s) is not float or timestamp_s - timestamp_s != 0.0:
                        timestamp_s = check_timestamp(timestamp_s)
                    if latest_ok_s is not None and timestamp_s > latest_ok_s:
                        raise InvalidKnowledge(
                            f"timestamp_s {timestamp_s!r} lies more than {future_s} s after "
                            f"this vehicle's mission time {now_s:.3f} s")
                    if not -MAX_TIME_S < timestamp_s < MAX_TIME_S:
                        raise InvalidKnowledge(
                            f"timestamp_s {timestamp_s!r} is beyond what the link carries "
                            f"(|timestamp_s| < {MAX_TIME_S:g})")
                    if prop == "type":
                        assert isinstance(value, str)
                        check_class(value)
                        batch_classes[entity] = value
                except InvalidKnowledge as exc:
                    raise InvalidKnowledge(f"{_item(index, entity, prop)}: {exc}") from None
                stored.append(PropertyValue(entity, prop, value, timestamp_s, vehicle,
                                            first + index))
                domains.append(term.domain)
            if batch_classes:  # only 'type' values can change an entity's class
                for index, pv in enumerate(stored):
                    if pv.prop != "type":
                        continue
                    current = self.store.entity_class(pv.entity)
                    value = pv.value
                    assert isinstance(value, str)
                    if current is not None and not (
                        is_subclass(value, current) or is_subclass(current, value)
                    ):
                        raise InvalidKnowledge(
                            f"{_item(index, pv.entity, pv.prop)}: {pv.entity} is a {current}; "
                            f"its type may be refined but not changed to the unrelated class "
                            f"{value}"
                        )
            known: dict[str, str | None] = {}
            fits_cache = FITS
            for index, pv in enumerate(stored):
                entity = pv.entity
                if entity in known:
                    cls = known[entity]
                else:
                    cls = batch_classes.get(entity) or self.store.entity_class(entity)
                    known[entity] = cls
                domain = domains[index]
                if cls is not None and fits_cache.get((cls, domain)):
                    continue
                if cls is None:
                    raise InvalidKnowledge(
                        f"{_item(index, entity, pv.prop)}: the class of {entity} is not known; "
                        "assert its 'type' first or in the same batch"
                    )
                if not fits(cls, domain):
                    raise InvalidKnowledge(
                        f"{_item(index, entity, pv.prop)}: property {pv.prop!r} applies to "
                        f"{domain}, but {entity} is a {cls}"
                    )
            if not stored:
                return []
            self._refuse_if_unsendable(stored, known, batch_classes)
            self.store.add_unsynced(stored)
            self._next_seq = first + len(stored)
            self.counters["asserted"] += len(stored)
        # Power durability: on disk before anyone hears of them (subscribers, the link, the
        # client's reply). The fsync runs without the service lock, so writers in other
        # threads append meanwhile and share the next one (group commit). If it fails (a
        # broken disk) the values are stored all the same: they are still announced, and
        # the writer gets the error.
        try:
            self.store.sync()
        finally:
            with self._lock:
                self._after_store(stored)
        return stored

    def _refuse_if_unsendable(self, stored: Sequence[PropertyValue],
                              known: Mapping[str, str | None],
                              batch_classes: Mapping[str, str]) -> None:
        """InvalidKnowledge for the first value too large for any link packet. Only long
        strings and vectors can be (every other value is a few bytes), so only they are
        measured."""
        max_bytes = self.link_packet_bytes
        if self.sync is None or max_bytes is None:
            return
        floor = max(1, max_bytes // 4)
        for index, pv in enumerate(stored):
            value = pv.value
            size = len(value) if isinstance(value, str | tuple) else 0
            if size * (8 if isinstance(value, tuple) else 1) < floor:
                continue
            cls = batch_classes.get(pv.entity) or known.get(pv.entity)
            if not self.sync.fits_packet(pv, cls, max_bytes):
                raise InvalidKnowledge(
                    f"{_item(index, pv.entity, pv.prop)}: the value does not fit in one "
                    f"{max_bytes}-byte link packet, so no peer could ever receive it "
                    "(shorten it, or split it over several properties)")

    def _refuse_if_busy(self, values: Sequence[NewValue]) -> None:
        if self.sync is not None and holds_reliable(values):
            backlog = self.backlog()
            if backlog.busy:
                self.counters["asserts_busy"] += 1
                raise refusal(backlog)

    def backlog(self) -> LinkBacklog:
        """What the link still owes each peer (empty without a sync core)."""
        with self._lock:
            if self.sync is None:
                return LinkBacklog()
            try:
                return self.sync.backlog(self.clock.now_s())
            except Exception:
                self.counters["link_errors"] += 1
                LOG.exception("sync core failed in backlog")
                return LinkBacklog()

    def _after_store(self, stored: list[PropertyValue]) -> None:
        self._hub.publish(stored, self.store.entity_class)
        if self.sync is not None:
            try:
                self.sync.on_stored(stored, self.clock.now_s())
            except Exception:
                self.counters["link_errors"] += 1
                LOG.exception("sync_core_failed", extra={"during": "on_stored"})

    # ----------------------------------------------------------------- reads
    def latest(self, entity: str, prop: str) -> PropertyValue | None:
        """The newest value of an Attribute, or None."""
        check_entity_id(entity)
        property_term(prop)
        return self.store.latest(entity, prop)  # the store is thread-safe: no service lock

    def history(
        self, entity: str, prop: str, start_s: float | None = None, end_s: float | None = None
    ) -> list[PropertyValue]:
        """Values of an Attribute with start_s <= timestamp_s <= end_s, oldest first."""
        check_entity_id(entity)
        property_term(prop)
        if start_s is not None:
            start_s = check_timestamp(start_s)
        if end_s is not None:
            end_s = check_timestamp(end_s)
        return self.store.history(entity, prop, start_s, end_s)

    def entity_class(self, entity: str) -> str | None:
        """The entity's most specific class, if known."""
        return self.store.entity_class(entity)

    def entities(self, cls: str) -> list[EntityState]:
        """Every usable entity of ``cls`` or a subclass, with its latest values, sorted by id.

        An entity whose class needs properties it lacks (``vocabulary.ENTITY_BUNDLES``: a
        Target without ``targetPosition``, a Task without ``target``) is incomplete and not
        listed until they arrive; ``latest``, ``history`` and SPARQL still show its values.
        """
        check_class(cls)
        out: list[EntityState] = []
        for entity in sorted(self.store.entities_of(cls)):
            entity_cls = self.store.entity_class(entity) or cls
            latest = self.store.latest_of_entity(entity)
            if not is_usable(entity_cls, latest):
                continue
            out.append(EntityState(entity, entity_cls, latest))
        return out

    def sparql(self, query: str) -> list[dict[str, Any]]:
        """A read-only SPARQL SELECT; InvalidKnowledge on a syntax error or an update.

        A query naming the local graph (``GRAPH id:local { ... }``) is answered from this
        vehicle's own liveness view alone (see ``wm_server.store.local_graph``). With a
        ``sparql_runner`` attached (the live server), store queries run in its worker
        process, bounded in time and size. No service lock is held: the store is
        thread-safe, and a long query must not hold up writes or the link."""
        if not isinstance(query, str):
            raise InvalidKnowledge("a SPARQL query must be a string")
        try:
            if names_local_graph(query):
                if self.sparql_runner is not None:  # bounded like any other query
                    return self.sparql_runner.run(
                        query, local=local_nquads(self.vehicle, self.liveness()))
                return query_local(self.vehicle, self.liveness(), query)
            if self.sparql_runner is not None:
                return self.sparql_runner.run(query)
            return self.store.sparql(query)
        except InvalidKnowledge:
            raise
        except ValueError as exc:
            raise InvalidKnowledge(f"SPARQL query refused: {exc}") from None

    # ----------------------------------------------------------------- interests, stats
    def declare_interest(self, interests: Sequence[Interest]) -> None:
        """Replace what this vehicle asks its peers for (passed to the sync core, now or
        once one is attached; kept in ``interests`` and told to ``on_interests``).

        InvalidKnowledge if there are more than MAX_INTERESTS or they would not fit in a
        link packet (MAX_INTEREST_BYTES)."""
        items = check_interests(interests)
        wire_bytes = interests_wire_bytes(items)
        if wire_bytes > MAX_INTEREST_BYTES:
            raise InvalidKnowledge(f"the interests take {wire_bytes} bytes on the link; at "
                                   f"most {MAX_INTEREST_BYTES} fit in a packet")
        with self._lock:
            self._interests = declared = tuple(items)
            self._interest_generation += 1
            generation = self._interest_generation
            if self.sync is not None:
                self.sync.set_local_interests(list(items), self.clock.now_s())
        if self.on_interests is not None:
            # Outside the service lock (the file is fsynced: asserts and the link must not
            # wait on a disk), one save at a time, and only the newest declaration's: a
            # newer one saves itself, so the file keeps the last.
            with self._interest_save_lock:
                if generation == self._interest_generation:
                    self.on_interests(declared)

    @property
    def interests(self) -> tuple[Interest, ...]:
        """What this vehicle last declared it wants from its peers (empty: nothing yet)."""
        return self._interests

    def liveness(self) -> list[PeerLiveness]:
        """This vehicle's view of each peer's liveness now (empty without a link)."""
        with self._lock:
            if self.liveness_tracker is None:
                return []
            return self.liveness_tracker.view(self.clock.now_s())

    def stats(self) -> dict[str, Any]:
        """Counters: values stored, entities by class, own seq, uptime, store bytes, sync.

        Only the sync core's part is read under the service lock, so stats answer while a
        long request runs."""
        by_class: dict[str, int] = {}
        for entity in self.store.entities_of("Entity"):  # 'type' applies to Entity only
            cls = self.store.entity_class(entity) or "Entity"
            by_class[cls] = by_class.get(cls, 0) + 1
        out: dict[str, Any] = {
            "vehicle": self.vehicle,
            "values_stored": self.store.count(),
            "entities_by_class": dict(sorted(by_class.items())),
            "own_seq": self._next_seq - 1,
            "uptime_s": self.clock.now_s() - self._started_s,
            "now_s": self.clock.now_s(),
            "store_bytes": self.store.size_bytes(),
            "subscribers": len(self._hub),
            "notify_errors": self._hub.callback_errors,
            "service": dict(self.counters),
            "requests_by_op": dict(self.requests_by_op),
            "errors_by_code": dict(self.errors_by_code),
        }
        for name, provider in self.extra_stats.items():
            try:
                out[name] = provider()
            except Exception:
                LOG.exception("stats_failed", extra={"section": name})
                out[name] = {"error": "failed to report"}
        if self.sync is not None:
            with self._lock:
                try:
                    out["sync"] = self.sync.stats()
                    out["peers_heard"] = self.sync.peers_heard()
                    if self.liveness_tracker is not None:
                        out["liveness"] = [p.as_dict() for p in self.liveness()]
                except Exception:
                    LOG.exception("sync_core_failed", extra={"during": "stats"})
                    out["sync"] = {"error": "sync core failed to report"}
        return out

    # ----------------------------------------------------------------- subscriptions
    def subscribe(
        self,
        callback: ChangeCallback,
        *,
        entity: str | None = None,
        cls: str | None = None,
        prop: str | None = None,
    ) -> Subscription:
        """Call ``callback(pv)`` for every newly stored value passing the filter.

        The callback runs on the thread that stored the value, while the service lock is
        held: it must be quick and must not block on another thread using the service.
        """
        return self._hub.add(ChangeFilter(entity, cls, prop), callback)

    def subscribe_batch(self, callback: BatchCallback) -> Subscription:
        """Call ``callback(values, class_of)`` once per stored batch, with every new value.

        ``class_of(entity)`` is the entity's class (memoised for the batch). Same thread
        and lock rules as :meth:`subscribe`.
        """
        return self._hub.add_batch(callback)

    # ----------------------------------------------------------------- link hooks
    def link_packet(self, now_s: float, max_bytes: int) -> bytes | None:
        """The packet to send in this vehicle's slot now, if the sync core has one."""
        with self._lock:
            if self.sync is None:
                return None
            try:
                packet = self.sync.packet_to_send(now_s, max_bytes)
            except Exception:
                self.counters["link_errors"] += 1
                LOG.exception("sync_core_failed", extra={"during": "packet_to_send"})
                return None
            if packet is not None:
                self.counters["link_packets_out"] += 1
            return packet

    def link_receive(self, data: bytes, now_s: float) -> int:
        """Take a packet off the link; store the new values it carries; return how many.

        Never raises: a bad packet is dropped and counted by the sync core, and a value
        that breaks the data model is dropped and counted here.
        """
        with self._lock:
            self.counters["link_packets_in"] += 1
            if self.sync is None:
                return 0
            try:
                received = self.sync.receive_packet(bytes(data), now_s)
                fresh: list[PropertyValue] = []
                seen: set[tuple[str, int]] = set()
                for pv in received:
                    if not valid_link_value(pv):
                        self.counters["link_values_rejected"] += 1
                        continue
                    if pv.fact_id in seen or self.store.contains(pv.source, pv.seq):
                        continue
                    seen.add(pv.fact_id)
                    fresh.append(pv)
                if not fresh:
                    return 0
                self.store.add_unsynced(fresh)
            except Exception:
                self.counters["link_errors"] += 1
                LOG.exception("link_receive_failed")
                return 0
        # On disk (power durability) before the values are announced or relayed; the link
        # driver acknowledges them only in its next packet, after this returns. A failed
        # fsync (a broken disk) is counted, never raised: the link thread must live on.
        try:
            self.store.sync()
        except Exception:
            self.counters["link_errors"] += 1
            LOG.exception("link_receive_sync_failed")
        with self._lock:
            self.counters["link_values_new"] += len(fresh)
            self._after_store(fresh)
        return len(fresh)
