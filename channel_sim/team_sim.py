# Rule: the simulated driver of the link. A whole team of real WorldModelServices runs in
# one process on a virtual clock; packets cross only through ChannelModel verdicts. One
# seed feeds every RNG (sub-RNGs derived in a fixed order), so a seed replays a run
# exactly. No threads, no sleeps, no wall clock.
"""SimTeam: a team of real world-model services on a simulated acoustic channel."""

from __future__ import annotations

import random
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from channel_sim.channel_model import ChannelModel, Delivery
from channel_sim.event_queue import EventHandle, EventQueue
from channel_sim.positions import PositionOf
from wm_client.clock import ManualClock
from wm_client.interest import Interest
from wm_client.local import LocalClient
from wm_client.model import PropertyValue, check_vehicle_id
from wm_server.link.settings import ChannelParams
from wm_server.link.tdma import DEFAULT_GUARD_S, TdmaSchedule
from wm_server.liveness import tracker_for
from wm_server.service import WorldModelService
from wm_server.store.memory import MemoryStore
from wm_server.sync.core import SyncCore

DEFAULT_TEAM_KEY = b"auvwm-simulated-team-key-000000"


@dataclass(frozen=True, slots=True)
class Faults:
    """Fault injection on delivered packets (tests of the sync core's robustness).

    Each delivered copy is, independently: duplicated (a second copy arrives
    ``duplicate_delay_s`` later) with ``duplicate_prob``; held back by a uniform extra
    delay up to ``reorder_max_delay_s`` (so packets arrive out of order); corrupted (one
    random byte flipped) with ``corrupt_prob``.
    """

    duplicate_prob: float = 0.0
    duplicate_delay_s: float = 5.0
    reorder_max_delay_s: float = 0.0
    corrupt_prob: float = 0.0

    def __post_init__(self) -> None:
        for name in ("duplicate_prob", "corrupt_prob"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {p!r}")
        if self.reorder_max_delay_s < 0 or self.duplicate_delay_s < 0:
            raise ValueError("fault delays must be >= 0")


@dataclass(frozen=True, slots=True)
class DeliveryEvent:
    """One packet copy handed to a receiver's service, and what it added to its store."""

    now_s: float
    source: str
    receiver: str
    packet_bytes: int
    new_values: tuple[PropertyValue, ...]
    data: bytes = b""
    duplicate: bool = False
    corrupted: bool = False


DeliveryObserver = Callable[[DeliveryEvent], None]


@dataclass(slots=True)
class VehicleLinkStats:
    """Per-vehicle link counters kept by the simulator."""

    slots: int = 0
    packets_sent: int = 0
    bytes_sent: int = 0
    packets_received: int = 0
    bytes_received: int = 0
    values_received: int = 0
    lost: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        """Plain dict form."""
        return {
            "slots": self.slots,
            "packets_sent": self.packets_sent,
            "bytes_sent": self.bytes_sent,
            "packets_received": self.packets_received,
            "bytes_received": self.bytes_received,
            "values_received": self.values_received,
            "lost": dict(self.lost),
        }


class SimTeam:
    """A team of real services (MemoryStore + SyncCore) over a simulated channel.

    Each vehicle transmits ``service.link_packet(now_s, max_packet_bytes)`` at the start
    of each of its TDMA slots; every other vehicle gets the copy the channel model lets
    through, at its ``deliver_at_s``, through ``service.link_receive``.
    ``link_repair=False`` runs every sync core in its paper-like mode (each value sent
    once, no acknowledgements or repair; see ``SyncCore``). A range-dependent
    channel (``params.range_model``) needs ``positions``, ``(vehicle, now_s) -> point``:
    the simulator's true positions (e.g. ``PositionTable`` for vehicles that hold still).
    ``relay`` turns the sync cores' relaying on or off; ``sync_options`` are further
    SyncCore keyword arguments (e.g. ``high_water_values``).
    """

    def __init__(
        self,
        vehicle_ids: Sequence[str],
        *,
        params: ChannelParams | None = None,
        seed: int = 0,
        team_key: bytes = DEFAULT_TEAM_KEY,
        interests_by_vehicle: Mapping[str, Sequence[Interest]] | None = None,
        slot_s: float | None = None,
        guard_s: float = DEFAULT_GUARD_S,
        start_s: float = 0.0,
        faults: Faults | None = None,
        link_repair: bool = True,
        positions: PositionOf | None = None,
        heartbeat_s: float = 30.0,
        relay: bool = True,
        sync_options: Mapping[str, Any] | None = None,
    ) -> None:
        if not vehicle_ids:
            raise ValueError("a team needs at least one vehicle")
        for v in vehicle_ids:
            check_vehicle_id(v)
        self.vehicles: tuple[str, ...] = tuple(vehicle_ids)
        self.params = params if params is not None else ChannelParams()
        self.seed = seed
        master = random.Random(seed)
        self.channel = ChannelModel(self.params, random.Random(master.getrandbits(64)),
                                    positions)
        self._fault_rng = random.Random(master.getrandbits(64))
        self.rng = random.Random(master.getrandbits(64))
        """A seeded RNG the caller may use (e.g. the mission simulator)."""
        self.clock = ManualClock(start_s)
        self.queue = EventQueue(self.clock)
        self.tdma = TdmaSchedule(self.vehicles, slot_s, self.params, guard_s=guard_s,
                                 epoch_s=start_s)
        self.faults = faults if faults is not None else Faults()
        self.heartbeat_s = float(heartbeat_s)
        self._observers: list[DeliveryObserver] = []
        self._stats = {v: VehicleLinkStats() for v in self.vehicles}
        self._stores: dict[str, MemoryStore] = {}
        self._services: dict[str, WorldModelService] = {}
        self._clients: dict[str, LocalClient] = {}
        self._collecting: list[PropertyValue] | None = None
        self._muted: set[str] = set()
        self._team_key = team_key
        self.link_repair = link_repair
        self.relay = relay
        self._sync_options = dict(sync_options or {})
        self._roster = sorted(self.vehicles)
        for v in self.vehicles:
            self._build(v, MemoryStore())
        self.restarts: dict[str, int] = {v: 0 for v in self.vehicles}
        if interests_by_vehicle:
            for v, interests in interests_by_vehicle.items():
                self.service(v).declare_interest(list(interests))
        self._slot_handles: dict[str, EventHandle] = {}
        for v in self.vehicles:
            self._schedule_slot(v, self.tdma.next_slot_start_s(v, start_s))

    # --- access --------------------------------------------------------------------------
    def service(self, vehicle: str) -> WorldModelService:
        """The world-model service of ``vehicle``."""
        try:
            return self._services[vehicle]
        except KeyError:
            raise KeyError(f"no vehicle {vehicle!r} in team {list(self.vehicles)}") from None

    def client(self, vehicle: str) -> LocalClient:
        """An in-process ``WorldModel`` client of ``vehicle``'s service."""
        self.service(vehicle)
        return self._clients[vehicle]

    def store(self, vehicle: str) -> MemoryStore:
        """The store under ``vehicle``'s service (tests inspect it directly)."""
        self.service(vehicle)
        return self._stores[vehicle]

    @property
    def now_s(self) -> float:
        """Current simulated mission time."""
        return self.clock.now_s()

    # --- scheduling ----------------------------------------------------------------------
    def call_at(self, t_s: float, fn: Callable[[], object]) -> EventHandle:
        """Run ``fn()`` at simulated time ``t_s``."""
        return self.queue.call_at(t_s, fn)

    def run_until(self, t_s: float) -> None:
        """Advance the simulation to ``t_s``, running every event due by then."""
        self.queue.run_until(t_s)

    def run_until_true(self, predicate: Callable[[], bool], deadline_s: float,
                       step_s: float | None = None) -> bool:
        """Advance in steps (one TDMA slot by default) until ``predicate()`` or deadline."""
        step = self.tdma.slot_s if step_s is None else step_s
        while not predicate():
            if self.now_s >= deadline_s:
                return False
            self.run_until(min(deadline_s, self.now_s + step))
        return True

    def on_delivery(self, observer: DeliveryObserver) -> None:
        """Call ``observer(event)`` after each packet copy is handed to a receiver."""
        self._observers.append(observer)

    def restart(self, vehicle: str, interests: Sequence[Interest] | None = None,
                ) -> WorldModelService:
        """Crash and restart ``vehicle``'s server now, keeping its store.

        A new SyncCore and WorldModelService are built over the same store (the service
        resumes its sequence numbers and tells the new core everything stored); the
        interests the old service had last (or ``interests``) are declared again, as the
        live server restores them from its data directory. Packets in
        flight to it still arrive, at the new service. Clients and subscriptions taken from
        the old service keep pointing at it: take new ones from :meth:`client` /
        :meth:`service` (the returned service).
        """
        store = self.store(vehicle)
        wanted = list(self.service(vehicle).interests if interests is None else interests)
        service = self._build(vehicle, store)
        if wanted:
            service.declare_interest(wanted)
        self.restarts[vehicle] += 1
        return service

    # --- faults and partitions -----------------------------------------------------------
    def partition(self, vehicle: str) -> None:
        """Cut ``vehicle`` off from every other vehicle, both ways."""
        self.service(vehicle)
        for other in self.vehicles:
            if other != vehicle:
                self.channel.block(vehicle, other)
                self.channel.block(other, vehicle)

    def heal(self) -> None:
        """Restore every cut link."""
        for a in self.vehicles:
            for b in self.vehicles:
                self.channel.unblock(a, b)

    def mute(self, vehicle: str, muted: bool = True) -> None:
        """Stop (or resume) ``vehicle``'s transmissions, e.g. a vehicle with a dead modem."""
        self.service(vehicle)
        if muted:
            self._muted.add(vehicle)
        else:
            self._muted.discard(vehicle)

    def inject(self, receiver: str, data: bytes, at_s: float | None = None) -> None:
        """Hand raw bytes to ``receiver``'s link at ``at_s`` (now by default), as if heard."""
        self.service(receiver)
        when = self.now_s if at_s is None else at_s
        self.call_at(when, lambda: self._hand_over("?", receiver, data, False, False))

    # --- stats ---------------------------------------------------------------------------
    def stats(self) -> dict[str, Any]:
        """Per-vehicle link counters, the channel's counters, and each sync core's stats."""
        return {
            "now_s": self.now_s,
            "vehicles": {v: s.as_dict() for v, s in self._stats.items()},
            "channel": self.channel.stats(),
            "sync": {v: self._services[v].stats().get("sync", {}) for v in self.vehicles},
        }

    # --- internals -----------------------------------------------------------------------
    def _build(self, vehicle: str, store: MemoryStore) -> WorldModelService:
        liveness = tracker_for(vehicle, self._roster, cycle_s=self.tdma.cycle_s,
                               slot_s=self.tdma.slot_s, heartbeat_s=self.heartbeat_s,
                               start_s=self.now_s)
        sync = SyncCore(vehicle, self._team_key, class_of=store.entity_class,
                        roster=self._roster, repair=self.link_repair,
                        heartbeat_s=self.heartbeat_s,
                        on_heard=liveness.heard, relay=self.relay, **self._sync_options)
        service = WorldModelService(vehicle, store, clock=self.clock, sync=sync,
                                    liveness=liveness)
        service.subscribe(self._collect)
        self._stores[vehicle] = store
        self._services[vehicle] = service
        self._clients[vehicle] = LocalClient(service)
        return service

    def _collect(self, pv: PropertyValue) -> None:
        if self._collecting is not None:
            self._collecting.append(pv)

    def _schedule_slot(self, vehicle: str, t_s: float) -> None:
        self._slot_handles[vehicle] = self.queue.call_at(t_s, lambda: self._slot(vehicle))

    def _slot(self, vehicle: str) -> None:
        now_s = self.now_s
        self._schedule_slot(vehicle, now_s + self.tdma.cycle_s)
        stats = self._stats[vehicle]
        stats.slots += 1
        if vehicle in self._muted:
            return
        data = self._services[vehicle].link_packet(now_s, self.params.max_packet_bytes)
        if not data:
            return
        stats.packets_sent += 1
        stats.bytes_sent += len(data)
        for delivery in self.channel.transmit(vehicle, self.vehicles, len(data), now_s):
            if delivery.dropped is not None:
                self._count_loss(delivery.receiver, delivery.dropped.value)
                continue
            self.queue.call_at(delivery.deliver_at_s,
                               lambda d=delivery: self._arrive(d, data))  # type: ignore[misc]

    def _arrive(self, delivery: Delivery, data: bytes) -> None:
        if not self.channel.settle(delivery):
            self._count_loss(delivery.receiver, "spoiled")
            return
        faults = self.faults
        rng = self._fault_rng
        if faults.reorder_max_delay_s > 0:
            extra_s = rng.uniform(0.0, faults.reorder_max_delay_s)
            self.queue.call_at(self.now_s + extra_s,
                               lambda: self._deliver_copy(delivery, data, False))
        else:
            self._deliver_copy(delivery, data, False)
        if faults.duplicate_prob > 0 and rng.random() < faults.duplicate_prob:
            self.queue.call_at(self.now_s + faults.duplicate_delay_s,
                               lambda: self._deliver_copy(delivery, data, True))

    def _deliver_copy(self, delivery: Delivery, data: bytes, duplicate: bool) -> None:
        corrupted = False
        faults = self.faults
        if faults.corrupt_prob > 0 and data and self._fault_rng.random() < faults.corrupt_prob:
            buf = bytearray(data)
            pos = self._fault_rng.randrange(len(buf))
            buf[pos] ^= 1 << self._fault_rng.randrange(8)
            data = bytes(buf)
            corrupted = True
        self._hand_over(delivery.source, delivery.receiver, data, duplicate, corrupted)

    def _hand_over(self, source: str, receiver: str, data: bytes, duplicate: bool,
                   corrupted: bool) -> None:
        stats = self._stats[receiver]
        stats.packets_received += 1
        stats.bytes_received += len(data)
        self._collecting = []
        try:
            self._services[receiver].link_receive(data, self.now_s)
            new_values = tuple(self._collecting)
        finally:
            self._collecting = None
        stats.values_received += len(new_values)
        if self._observers:
            event = DeliveryEvent(self.now_s, source, receiver, len(data), new_values, data,
                                  duplicate, corrupted)
            for observer in self._observers:
                observer(event)

    def _count_loss(self, receiver: str, reason: str) -> None:
        lost = self._stats[receiver].lost
        lost[reason] = lost.get(reason, 0) + 1
