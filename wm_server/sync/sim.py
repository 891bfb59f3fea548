# Rule: a tiny pure team harness for the sync core, shipped as product code so tests and
# benchmarks drive the real core the same way: N SyncCores with dict stores, round-robin
# TDMA slots, and a seeded lossy broadcast (loss, duplication, jitter, corruption,
# partitions). Virtual time only: no clocks, sleeps, threads or sockets.
"""LossyTeam: drive several SyncCores over a simulated broadcast link."""

from __future__ import annotations

import heapq
import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from wm_client.interest import Interest, matches_any
from wm_client.model import AttributeKey, PropertyValue, Value
from wm_client.vocabulary import PROPERTIES_BY_NAME, Delivery
from wm_server.sync.core import SyncCore
from wm_server.sync.send_index import order_key
from wm_server.sync.wire import quantise_time, quantise_value

FactId = tuple[str, int]


@dataclass(slots=True)
class Replica:
    """One vehicle of the harness: its core, its dict store and its own seq counter."""

    vehicle: str
    core: SyncCore
    interests: tuple[Interest, ...] = ()
    store: dict[FactId, PropertyValue] = field(default_factory=dict)
    classes: dict[str, str] = field(default_factory=dict)
    last_seq: int = 0
    arrived_s: dict[FactId, float] = field(default_factory=dict)

    def keep(self, values: Sequence[PropertyValue], now_s: float) -> None:
        """Store values (idempotent), note when each first arrived, learn classes."""
        for value in values:
            self.arrived_s.setdefault(value.fact_id, now_s)
            self.store[value.fact_id] = value
            if value.prop == "type" and isinstance(value.value, str):
                self.classes[value.entity] = value.value

    def latest(self) -> dict[AttributeKey, PropertyValue]:
        """The newest stored value of every attribute."""
        out: dict[AttributeKey, PropertyValue] = {}
        for value in self.store.values():
            current = out.get(value.key)
            if current is None or order_key(value) > order_key(current):
                out[value.key] = value
        return out


@dataclass(order=True, slots=True)
class _Delivery:
    at_s: float
    order: int
    dst: str = field(compare=False)
    data: bytes = field(compare=False)


class LossyTeam:
    """A team of SyncCores on a seeded lossy broadcast channel with TDMA slots.

    Vehicle i transmits at ``k * cycle_s + i * slot_s``; each other vehicle hears the packet
    ``latency_s`` (+ up to ``jitter_s``) later unless it is lost (probability ``per``) or the
    link is in ``blocked``; a heard packet is duplicated with ``duplicate_p`` and has one
    byte flipped with ``corrupt_p``.
    """

    def __init__(
        self,
        vehicles: Sequence[str],
        team_key: bytes,
        *,
        per: float,
        rng: random.Random,
        slot_s: float = 10.0 / 3.0,
        latency_s: float = 2.0,
        jitter_s: float = 0.0,
        duplicate_p: float = 0.0,
        corrupt_p: float = 0.0,
        max_bytes: int = 512,
        core_options: dict[str, Any] | None = None,
    ) -> None:
        self.vehicles = tuple(vehicles)
        self.key = team_key
        self.per = per
        self.rng = rng
        self.slot_s = slot_s
        self.latency_s = latency_s
        self.jitter_s = jitter_s
        self.duplicate_p = duplicate_p
        self.corrupt_p = corrupt_p
        self.max_bytes = max_bytes
        self.core_options = dict(core_options or {})
        self.now_s = 0.0
        self.blocked: set[tuple[str, str]] = set()
        self.packet_sizes: list[int] = []
        self.replicas = {v: self._new_replica(v) for v in self.vehicles}
        self._queue: list[_Delivery] = []
        self._order = 0
        self._slot = 0

    def _new_replica(self, vehicle: str, old: Replica | None = None) -> Replica:
        holder: dict[str, Replica] = {}

        def class_of(entity: str) -> str | None:
            return holder["r"].classes.get(entity)

        core = SyncCore(vehicle, self.key, class_of=class_of, roster=self.vehicles,
                        **self.core_options)
        replica = Replica(vehicle, core)
        holder["r"] = replica
        if old is not None:
            replica.store, replica.classes, replica.last_seq = old.store, old.classes, old.last_seq
            replica.arrived_s = old.arrived_s
            replica.interests = old.interests
            core.set_local_interests(old.interests, self.now_s)
            core.on_stored(list(old.store.values()), self.now_s)
        return replica

    def set_interests(self, vehicle: str, interests: Sequence[Interest]) -> None:
        """Declare what ``vehicle`` wants from its peers."""
        replica = self.replicas[vehicle]
        replica.interests = tuple(interests)
        replica.core.set_local_interests(replica.interests, self.now_s)

    def write(self, vehicle: str, entity: str, prop: str, value: Value) -> PropertyValue:
        """A local assert on ``vehicle`` at the current time."""
        replica = self.replicas[vehicle]
        replica.last_seq += 1
        pv = PropertyValue(entity, prop, value, self.now_s, vehicle, replica.last_seq)
        replica.keep([pv], self.now_s)
        replica.core.on_stored([pv], self.now_s)
        return pv

    def restart(self, vehicle: str) -> None:
        """Replace ``vehicle``'s core by a new one fed the whole store (a server restart)."""
        self.replicas[vehicle] = self._new_replica(vehicle, self.replicas[vehicle])

    def _deliver_until(self, t_s: float) -> None:
        while self._queue and self._queue[0].at_s <= t_s:
            item = heapq.heappop(self._queue)
            self.now_s = max(self.now_s, item.at_s)
            replica = self.replicas[item.dst]
            values = replica.core.receive_packet(item.data, self.now_s)
            replica.keep(values, self.now_s)
            replica.core.on_stored(values, self.now_s)

    def _broadcast(self, src: str, data: bytes) -> None:
        self.packet_sizes.append(len(data))
        for dst in self.vehicles:
            if dst == src or (src, dst) in self.blocked or self.rng.random() < self.per:
                continue
            copies = 2 if self.rng.random() < self.duplicate_p else 1
            for _ in range(copies):
                packet = data
                if self.rng.random() < self.corrupt_p:
                    i = self.rng.randrange(len(packet))
                    packet = packet[:i] + bytes([packet[i] ^ (1 << self.rng.randrange(8))]) + (
                        packet[i + 1:]
                    )
                at_s = self.now_s + self.latency_s + self.rng.uniform(0.0, self.jitter_s)
                self._order += 1
                heapq.heappush(self._queue, _Delivery(at_s, self._order, dst, packet))

    def next_slot_s(self, vehicle: str) -> float:
        """Start time of ``vehicle``'s next slot that has not run yet."""
        slot = self._slot
        while self.vehicles[slot % len(self.vehicles)] != vehicle:
            slot += 1
        return slot * self.slot_s

    def step(self) -> None:
        """Run the next TDMA slot (deliveries due before it first)."""
        t_s = self._slot * self.slot_s
        self._deliver_until(t_s)
        self.now_s = max(self.now_s, t_s)
        src = self.vehicles[self._slot % len(self.vehicles)]
        self._slot += 1
        data = self.replicas[src].core.packet_to_send(self.now_s, self.max_bytes)
        if data is not None:
            self._broadcast(src, data)

    def run_until(self, done: Callable[[], bool], max_s: float) -> float | None:
        """Step until ``done()`` or ``max_s`` of virtual time; the time it took, or None."""
        start_s = self.now_s
        while self.now_s - start_s <= max_s:
            if done():
                return self.now_s - start_s
            self.step()
        return None

    def run_for(self, duration_s: float) -> None:
        """Step for ``duration_s`` of virtual time."""
        end_s = self.now_s + duration_s
        while self._slot * self.slot_s <= end_s:
            self.step()

    def class_of(self, entity: str) -> str | None:
        """The entity's class as any vehicle wrote it (ground truth for the checks)."""
        for replica in self.replicas.values():
            if entity in replica.classes:
                return replica.classes[entity]
        return None

    def expected(self, vehicle: str) -> list[PropertyValue]:
        """Every value written by another vehicle that ``vehicle``'s interests match."""
        interests = self.replicas[vehicle].interests
        return [
            v for origin, r in self.replicas.items() if origin != vehicle
            for v in r.store.values()
            if v.source == origin and matches_any(interests, v.entity, self.class_of(v.entity),
                                                  v.prop)
        ]

    def problems(self) -> list[str]:
        """What keeps the team from having converged (empty when it has).

        For every vehicle: every RELIABLE value it asked for is stored; for every attribute
        it asked for, its newest value is the team's newest (same source and seq, its own
        writes included); stored values equal the writer's within the wire resolution; and
        it stores no value from a peer that it did not ask for.
        """
        out: list[str] = []
        for vehicle, replica in self.replicas.items():
            expected = self.expected(vehicle)
            wanted = {v.fact_id for v in expected}
            newest: dict[AttributeKey, PropertyValue] = {}
            keys = {v.key for v in expected}
            own = [v for v in replica.store.values() if v.source == vehicle and v.key in keys]
            for value in [*expected, *own]:
                current = newest.get(value.key)
                if current is None or order_key(value) > order_key(current):
                    newest[value.key] = value
            have = replica.latest()
            for value in expected:
                term = PROPERTIES_BY_NAME[value.prop]
                got = replica.store.get(value.fact_id)
                if term.delivery is Delivery.RELIABLE and got is None:
                    out.append(f"{vehicle} lacks {value.fact_id} {value.entity} {value.prop}")
                if got is not None and (
                    got.value != quantise_value(term, value.value)
                    or got.timestamp_s != quantise_time(value.timestamp_s)
                ):
                    out.append(f"{vehicle} holds {got} for {value}")
            for key, value in newest.items():
                mine = have.get(key)
                if mine is None or mine.fact_id != value.fact_id:
                    out.append(f"{vehicle} latest {key} is {mine and mine.fact_id}, "
                               f"not {value.fact_id}")
            for fact in replica.store:
                if fact[0] != vehicle and fact not in wanted:
                    out.append(f"{vehicle} stores unasked {fact}")
        return out
