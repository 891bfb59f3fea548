# Rule: what goes into one packet, in classes, not by strict priority (docs/replication.md
# "Scheduling"). 1. Latest-only state (positions, assignments, status) first, within a
# guaranteed share: this vehicle's own state before anything, then the state whose
# receivers' copies are oldest. 2. Reliable backlog in the rest, whole entity bundles,
# by priority then oldest-wanted. 3. State beyond its share. 4. Values still in flight,
# again, in the space left: our own, then others' on their way to a peer that does not
# hear their writer (a relay may be its only path: the writer died). Others' values
# (relaying) take at most their share while our own compete for the room (then whatever
# room is left), and go only where a peer is known or presumed to lack them.
"""The packet scheduler of the sync core."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field

from wm_client.model import AttributeKey, PropertyValue
from wm_client.vocabulary import PROPERTIES_BY_NAME, Delivery, entity_bundle
from wm_server.sync.codec import PacketBuilder
from wm_server.sync.peers import FactId, PeerState
from wm_server.sync.send_index import SendIndex
from wm_server.sync.varint import WireError

MAX_ADD_FAILURES = 4  # stop scanning after this many units in a row did not fit
RELAY_WAIT_CYCLES = 1.5  # a writer gives relayers this long to repair a reported loss
MIN_VALUE_BYTES = 4  # prop, value, dt, dseq: no value takes less; stop with less room


@dataclass(frozen=True, slots=True)
class FillPolicy:
    """The scheduler's knobs (defaults documented in docs/replication.md).

    ``state_share``: share of a packet's room for values reserved for latest-only state.
    ``relay_share``: the most of that room others' values may take while our own values
    wait for it (room our own values leave goes to others' too). ``relay_delay_cycles``:
    a value of another vehicle is relayed to a peer with no evidence that the peer lacks
    it only after it has been known here, and carried by nobody, this many TDMA cycles.
    ``hear_window_cycles``: a peer whose reports on a vehicle have not moved forward for
    this many cycles is taken not to hear it (so it relies on relays). Cycles are this
    vehicle's measured slot interval, so the rules scale with the team. ``eager_state``:
    relay others' latest-only state as soon as a peer is not known to hold it (fresh
    positions matter more than bytes).
    """

    state_share: float = 0.3
    relay_share: float = 0.5
    relay_delay_cycles: float = 1.0
    hear_window_cycles: float = 6.0
    eager_state: bool = True
    redundant: bool = True


@dataclass(frozen=True, slots=True)
class Carriage:
    """What this vehicle saw of each fact on the link: when a packet (ours or one heard)
    last carried it, when a packet of another vehicle last did, and our slot interval (one
    TDMA cycle: the time a peer's report on a packet takes to come back)."""

    carried_s: Mapping[FactId, float]
    relayed_s: Mapping[FactId, float]
    cycle_s: float


@dataclass(slots=True)
class FillCounts:
    """What one fill put in the packet (values and bytes by class)."""

    sent: int = 0
    relayed: int = 0
    resent: int = 0
    unencodable: list[FactId] = field(default_factory=list)
    too_large: list[FactId] = field(default_factory=list)
    """Values larger than a packet holding nothing else: they can never be sent."""
    bundles: int = 0
    state_bytes: int = 0
    reliable_bytes: int = 0
    relayed_bytes: int = 0


def priority(value: PropertyValue) -> int:
    """The send priority of a value's property (lower goes first)."""
    term = PROPERTIES_BY_NAME.get(value.prop)
    return term.priority if term is not None else 99


def is_latest(value: PropertyValue) -> bool:
    """True for latest-only (state) values."""
    term = PROPERTIES_BY_NAME.get(value.prop)
    return term is not None and term.delivery is Delivery.LATEST


class _Fill:
    def __init__(self, builder: PacketBuilder, vehicle: str, peers: Sequence[PeerState],
                 index: SendIndex, class_of: Callable[[str], str | None], now_s: float,
                 policy: FillPolicy, carriage: Carriage) -> None:
        self.builder = builder
        self.carried_s = carriage.carried_s
        self.relayed_s = carriage.relayed_s
        self.cycle_s = carriage.cycle_s
        self.hear_window_s = policy.hear_window_cycles * carriage.cycle_s
        self.vehicle = vehicle
        self.peers = [p for p in peers if p.interests is not None]
        self.index = index
        self.class_of = class_of
        self.now_s = now_s
        self.policy = policy
        self.counts = FillCounts()
        room = max(builder.room_bytes, 0)
        self.state_budget = policy.state_share * room
        self.relay_budget = policy.relay_share * room
        self.in_packet: set[FactId] = set()
        self.failures = 0
        self._wire_class: dict[str, str | None] = {}

    # --- who needs what -------------------------------------------------------------
    def due(self, peer: PeerState, fact: FactId) -> bool:
        """May ``fact`` (pending for ``peer``) go to it now? Our own values unless the peer
        reported missing it less than RELAY_WAIT_CYCLES ago and another vehicle relayed it
        since or holds it and hears the peer (a relayer repairs it); others' when the peer
        reported missing the packet that carried it and nobody has carried it since, when
        the peer does not hear the writer, or after ``relay_delay_cycles``."""
        value = self.index.candidates[fact]
        missed_s = peer.missed.get(fact)
        if value.source == self.vehicle:
            if missed_s is None:
                return True
            wait_s = RELAY_WAIT_CYCLES * self.cycle_s
            relayed_s = self.relayed_s.get(fact)
            if relayed_s is not None and relayed_s >= missed_s and (
                    self.now_s - relayed_s <= wait_s):
                return False  # relayed since the report: await the report on the relay
            return self.now_s - missed_s > wait_s or not self.can_relay(peer, fact)
        policy = self.policy
        if policy.eager_state and is_latest(value):
            return True
        if missed_s is not None and missed_s > self.carried_s.get(fact, -1.0):
            return True
        if peer.deaf_to(value.source, self.now_s, self.hear_window_s):
            return True
        info = self.index.info[fact]
        return not info.quiet and self.now_s - max(
            info.known_s, self.carried_s.get(fact, -1.0)) >= (
                policy.relay_delay_cycles * self.cycle_s)

    def can_relay(self, peer: PeerState, fact: FactId) -> bool:
        """True if another peer is known to hold ``fact`` and to hear ``peer``: it can
        repair the loss in its own slot, so ours can carry something new."""
        window_s = self.hear_window_s
        return any(other is not peer and fact in other.held
                   and other.hears_recently(peer.name, self.now_s, window_s)
                   for other in self.peers)

    def gather(self) -> tuple[dict[FactId, float], dict[FactId, tuple[int, int]]]:
        """Due facts (with the age of the peers' copies for state), and facts in flight
        (number of peers, oldest packet seq): our own, and others' on their way to a peer
        that does not hear their writer (we may be its only path to them)."""
        due: dict[FactId, float] = {}
        again: dict[FactId, tuple[int, int]] = {}
        candidates = self.index.candidates
        now_s = self.now_s
        for peer in self.peers:
            for fact in peer.want:
                seq = peer.inflight.get(fact)
                if seq is not None:
                    source = candidates[fact].source
                    if source != self.vehicle and not peer.deaf_to(
                            source, now_s, self.hear_window_s):
                        continue
                    count, oldest = again.get(fact, (0, seq))
                    again[fact] = (count + 1, min(seq, oldest))
                elif self.due(peer, fact):
                    value = candidates[fact]
                    known = peer.held_latest.get(value.key)
                    since_s = known[0] if known is not None else value.timestamp_s
                    due[fact] = due.get(fact, 0.0) + max(now_s - since_s, 0.0)
        return due, again

    # --- adding -----------------------------------------------------------------------
    def wire_class(self, entity: str) -> str | None:
        """The class to send with the entity's values: None when every peer holds the
        entity's type already (it knows the class)."""
        if entity in self._wire_class:
            return self._wire_class[entity]
        cls = self.class_of(entity)
        type_value = self.index.latest.get(AttributeKey(entity, "type"))
        if cls is not None and type_value is not None and type_value.value == cls and all(
                peer.holds_version(type_value) for peer in self.peers):
            cls = None
        self._wire_class[entity] = cls
        return cls

    def add_unit(self, facts: Sequence[FactId], *, resend: bool, relay_ok: bool) -> bool:
        """Add ``facts`` together or not at all; True if they went in."""
        builder = self.builder
        if self.failures >= MAX_ADD_FAILURES or builder.room_bytes < MIN_VALUE_BYTES:
            return False
        candidates = self.index.candidates
        values = [candidates[f] for f in facts if f not in self.in_packet]
        if not values:
            return True
        relayed = any(v.source != self.vehicle for v in values)
        if relayed and not relay_ok:
            return False
        mark = builder.checkpoint()
        before = builder.size_bytes
        for value in values:
            try:
                added = builder.try_add(value, self.wire_class(value.entity))
            except (WireError, KeyError, OverflowError):
                builder.rollback(mark)
                self.counts.unencodable.append(value.fact_id)
                return False
            if not added:
                builder.rollback(mark)
                if builder.values:
                    self.failures += 1
                elif not builder.fits_alone(value, self.wire_class(value.entity)):
                    self.counts.too_large.append(value.fact_id)
                return False
        self.failures = 0
        used = builder.size_bytes - before
        counts = self.counts
        for value in values:
            self.in_packet.add(value.fact_id)
            if resend:
                counts.resent += 1
            elif value.source == self.vehicle:
                counts.sent += 1
            else:
                counts.relayed += 1
        if relayed:
            counts.relayed_bytes += used
        if all(is_latest(v) for v in values):
            counts.state_bytes += used
        else:
            counts.reliable_bytes += used
        if len(values) > 1:
            counts.bundles += 1
        return True

    def relay_room(self) -> bool:
        return self.counts.relayed_bytes < self.relay_budget

    # --- units ------------------------------------------------------------------------
    def units(self, facts: Iterable[FactId]) -> tuple[list[list[FactId]], list[FactId]]:
        """Split facts into reliable units (bundles of an entity's together-values, which
        may include its latest-only ones, or single values) and free latest-only state."""
        by_entity: dict[str, list[FactId]] = {}
        candidates = self.index.candidates
        for fact in facts:
            by_entity.setdefault(candidates[fact].entity, []).append(fact)
        units: list[list[FactId]] = []
        state: list[FactId] = []
        for entity, entity_facts in by_entity.items():
            bundle = entity_bundle(self.class_of(entity))
            together: list[FactId] = []
            if bundle is not None:
                together = [f for f in entity_facts if candidates[f].prop in bundle.together]
            if bundle is not None and together and not all(
                    is_latest(candidates[f]) for f in together):
                units.append(self.bundle_members(entity, bundle.together) or together)
                rest = [f for f in entity_facts if f not in together]
            else:
                rest = entity_facts
            for fact in rest:
                if is_latest(candidates[fact]):
                    state.append(fact)
                else:
                    units.append([fact])
        return units, state

    def bundle_members(self, entity: str, props: tuple[str, ...]) -> list[FactId]:
        """Every candidate of ``entity`` among ``props`` that some peer still lacks."""
        out = []
        for fact in sorted(self.index.by_entity.get(entity, ())):
            value = self.index.candidates[fact]
            if value.prop in props and any(fact in p.want for p in self.peers):
                out.append(fact)
        return out

    def unit_key(self, unit: Sequence[FactId]) -> tuple[int, int]:
        candidates, info = self.index.candidates, self.index.info
        return (min(priority(candidates[f]) for f in unit), min(info[f].order for f in unit))

    def run(self) -> FillCounts:
        due, again = self.gather()
        units, state = self.units(due)
        own_entity = "vehicle/" + self.vehicle
        candidates, info = self.index.candidates, self.index.info
        state.sort(key=lambda f: (candidates[f].entity != own_entity, -due[f], info[f].order))
        left: list[FactId] = []
        for fact in state:  # 1. state, within its share
            if self.counts.state_bytes >= self.state_budget or not self.add_unit(
                    [fact], resend=False, relay_ok=self.relay_room()):
                left.append(fact)
        units.sort(key=self.unit_key)
        for unit in units:  # 2. reliable backlog
            self.add_unit(unit, resend=False, relay_ok=self.relay_room())
        for fact in left:  # 3. state beyond its share
            self.add_unit([fact], resend=False, relay_ok=self.relay_room())
        for unit in [*units, *([f] for f in left)]:  # others' beyond theirs, in the room left
            self.add_unit(unit, resend=False, relay_ok=True)
        if self.policy.redundant:  # 4. values in flight again: ours, then relays to the deaf
            resend = [f for f in again if f not in due and f not in self.in_packet]
            resend.sort(key=lambda f: (candidates[f].source != self.vehicle, -again[f][0],
                                       again[f][1], info[f].order))
            units2, state2 = self.units(resend)
            for unit in [*units2, *([f] for f in state2)]:
                self.add_unit(unit, resend=True, relay_ok=self.relay_room())
        return self.counts


def fill_packet(builder: PacketBuilder, vehicle: str, peers: Sequence[PeerState],
                index: SendIndex, class_of: Callable[[str], str | None], now_s: float,
                policy: FillPolicy, carriage: Carriage) -> FillCounts:
    """Add values to ``builder`` while they fit, in the order described above."""
    return _Fill(builder, vehicle, peers, index, class_of, now_s, policy, carriage).run()
