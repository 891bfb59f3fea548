# Rule: the sans-I/O replication core. It is handed `now_s` and bytes and returns bytes,
# values and its next timer time; it never reads a clock, sleeps, touches a socket or
# imports zenoh/RDF libraries. Packets are acknowledged by packet number (a broadcast
# serves every receiver), so gaps left by interest filtering are never mistaken for loss.
# With relaying, any holder forwards what a peer wants and lacks; values keep their
# original (source, seq), so merging stays a set union and nothing can loop.
"""SyncCore: the LinkSync implementation (interests, acks, repair, relaying, scheduling)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

from wm_client.api import LinkBacklog
from wm_client.interest import Interest, matches_any
from wm_client.model import PropertyValue
from wm_server.sync.auth import check_team_key
from wm_server.sync.backlog import LinkMeter, link_backlog, peer_stats
from wm_server.sync.codec import (
    MAX_INTEREST_BYTES,
    MAX_INTERESTS,
    AckEntry,
    Packet,
    PacketBuilder,
    PacketError,
    decode_packet,
    interest_hash,
    interests_wire_bytes,
    short_hash,
)
from wm_server.sync.fill import Carriage, FillPolicy, fill_packet
from wm_server.sync.holdings import Holdings
from wm_server.sync.overheard import HeardLog
from wm_server.sync.peers import FactId, PeerState
from wm_server.sync.reports import report_on_other, report_on_us
from wm_server.sync.send_index import IndexChange
from wm_server.sync.sent_log import SentLog
from wm_server.sync.varint import WireError

DEFAULT_CYCLE_S = 30.0  # our slot interval until it has been measured

_COUNTERS = (
    "packets_sent", "bytes_sent", "packets_received", "bytes_received", "values_sent",
    "values_resent", "values_relayed", "values_received", "values_duplicate",
    "values_declined", "values_unencodable", "values_too_large", "values_bad_source",
    "values_future",
    "bundles_sent", "heartbeats_sent", "interests_sent", "packets_lost_reported",
    "packets_timed_out", "packet_too_small",
)


class SyncCore:
    """Replicates PropertyValues to and from peers over a lossy broadcast link.

    ``class_of(entity)`` asks the local store an entity's class (used for interest
    matching; the core also learns classes from ``type`` values and from packets).
    ``roster`` (every vehicle id of the team) lets packets use 1-byte vehicle ids; all
    vehicles of a team must be given the same roster. ``heartbeat_s`` bounds the silence
    between our packets; a packet not reported on by a peer within ``rto_s`` counts as lost
    for it; a packet whose base time is further than ``max_packet_age_s`` from ``now_s``
    is dropped as stale (None disables the check); a value stamped more than
    ``max_future_s`` after ``now_s`` is dropped and counted (``values_future``), so a peer
    cannot pin an Attribute's latest value with a far-future timestamp. ``redundant_fill``
    re-sends values still in flight in the space a packet has left. After a packet that
    carried values or new interests, we keep sending packets carrying the acknowledgement,
    even with nothing else to say, until the peer reports having heard one of them (at most
    ``ack_repeats``).

    ``repair=False`` is the paper-like mode (what the paper's description implies): each
    value goes out in one packet and is then taken as delivered to every peer that wanted
    it. No acknowledgements are sent or awaited, nothing is retransmitted, sent redundantly
    or relayed, and since nobody confirms interests they ride on every packet.
    ``on_heard(source, packet_seq, now_s)`` is told of every authentic, fresh packet (the
    liveness tracker's evidence). ``heartbeat_s`` 0 sends a packet in every own slot.

    ``relay`` forwards other vehicles' values that a peer wants and lacks. ``policy`` is
    the scheduler's (:class:`FillPolicy`). ``high_water_values``: a live peer owed this
    many of our RELIABLE values makes :meth:`backlog` busy (None: never); a peer is live
    if heard within ``peer_live_s``.
    """

    def __init__(
        self,
        vehicle: str,
        team_key: bytes,
        *,
        class_of: Callable[[str], str | None],
        roster: Sequence[str] | None = None,
        heartbeat_s: float = 30.0,
        rto_s: float = 300.0,
        max_packet_age_s: float | None = 300.0,
        max_future_s: float | None = 60.0,
        redundant_fill: bool = True,
        ack_repeats: int = 6,
        repair: bool = True,
        on_heard: Callable[[str, int, float], None] | None = None,
        relay: bool = True,
        policy: FillPolicy | None = None,
        high_water_values: int | None = 1000,
        peer_live_s: float = 600.0,
    ) -> None:
        self._vehicle = vehicle
        self._key = check_team_key(team_key)
        self._roster: tuple[str, ...] = tuple(sorted(roster)) if roster else ()
        if roster and vehicle not in self._roster:
            raise ValueError(f"vehicle {vehicle!r} is not in the roster {self._roster}")
        self.heartbeat_s = heartbeat_s
        self.rto_s = rto_s
        self.max_packet_age_s = max_packet_age_s
        self.max_future_s = max_future_s
        self.ack_repeats = max(1, ack_repeats)
        self.repair = repair
        self._on_heard = on_heard
        self.relay = relay and repair  # relaying needs acknowledgements as its evidence
        base = policy if policy is not None else FillPolicy()
        self.policy = dataclasses.replace(
            base, redundant=base.redundant and redundant_fill and repair)
        self.high_water_values = high_water_values
        self.peer_live_s = peer_live_s
        self._carried_s: dict[FactId, float] = {}  # last time a packet carried the fact
        self._relayed_s: dict[FactId, float] = {}  # ... a packet of another vehicle
        self._interests: tuple[Interest, ...] = ()
        self._interest_hash = interest_hash(())
        self._peers: dict[str, PeerState] = {}
        self._holdings = Holdings(vehicle, self._peers, relay=self.relay, class_of=class_of,
                                  roster=self._roster)
        self._index = self._holdings.index
        for name in self._roster:
            if name != vehicle:
                self._add_peer(name)
        self._sent = SentLog()
        self._heard = HeardLog()
        self._meter = LinkMeter()
        self._next_seq: int | None = None
        self._first_seq: int | None = None
        self._last_sent_s: float | None = None
        self._now_s: float | None = None
        self._started = False
        self._counts: dict[str, int] = dict.fromkeys(_COUNTERS, 0)
        self._dropped: dict[str, int] = {}

    # --- LinkSync ---------------------------------------------------------------

    @property
    def vehicle(self) -> str:
        """This vehicle's id (the packet source id)."""
        return self._vehicle

    def on_stored(self, values: Sequence[PropertyValue], now_s: float) -> None:
        """Tell the core about values now in the local store (written here or received)."""
        self._tick(now_s)
        change = IndexChange()
        quiet = not self._started  # loaded at start-up: relayed only on evidence
        for value in values:
            self._holdings.note(value, change, now_s, quiet)
        self._apply(change)

    def set_local_interests(self, interests: Sequence[Interest], now_s: float) -> None:
        """What this vehicle wants from its peers; announced over the link until confirmed."""
        self._tick(now_s)
        items = tuple(interests)
        if len(items) > MAX_INTERESTS or not all(isinstance(i, Interest) for i in items):
            raise ValueError(f"interests must be at most {MAX_INTERESTS} Interest values")
        wire_bytes = interests_wire_bytes(items)
        if wire_bytes > MAX_INTEREST_BYTES:
            raise ValueError(f"the interests take {wire_bytes} bytes on the link; at most "
                             f"{MAX_INTEREST_BYTES} fit in a packet")
        self._interests = items
        self._interest_hash = interest_hash(items)
        for peer in self._peers.values():
            peer.confirms_my_interests = False

    def receive_packet(self, data: bytes, now_s: float) -> list[PropertyValue]:
        """Take one packet off the link; return the new values the store should keep.

        Drops (and counts in ``stats()["dropped"]``) packets that are truncated, of another
        version, fail the tag, do not decode, come from ourselves or outside the roster,
        are stale, or replay a packet seq. Never raises.
        """
        try:
            self._tick(now_s)
            self._started = True
            self._counts["bytes_received"] += len(data)
            packet = decode_packet(data, self._key, self._roster)
            return self._accept(packet, now_s)
        except PacketError as exc:
            self._drop(exc.reason)
        except Exception:  # a bug of ours must not stop the daemon; count it
            self._drop("internal_error")
        return []

    def packet_to_send(self, now_s: float, max_bytes: int) -> bytes | None:
        """The packet to transmit in this vehicle's slot now (at most max_bytes), if any."""
        self._tick(now_s)
        self._started = True
        self._meter.slot(now_s)
        self._counts["packets_timed_out"] += self._sent.expire(now_s, self.rto_s, self._peers)
        owe_ack = self.repair and any(p.owes_ack for p in self._peers.values())
        heard_unconfirmed = self.repair and any(
            not p.confirms_my_interests for p in self._peers.values() if p.last_heard_s is not None
        )
        heartbeat = self._last_sent_s is None or now_s - self._last_sent_s >= self.heartbeat_s
        builder = self._builder(now_s, max_bytes)
        if not builder.fits():
            self._counts["packet_too_small"] += 1
            return None
        if self.repair:
            builder.set_acks(self._ack_entries())
        if self._owes_interests():
            builder.set_interests(self._interests)
        room = builder.room_bytes
        filled = fill_packet(builder, self._vehicle, list(self._peers.values()), self._index,
                             self._holdings.class_of, now_s, self.policy, Carriage(
                                 self._carried_s, self._relayed_s,
                                 self._meter.slot_interval_s or DEFAULT_CYCLE_S))
        for fact in filled.unencodable:
            if self._holdings.give_up(fact):
                self._counts["values_unencodable"] += 1
        for fact in filled.too_large:  # never fits: left waiting, it would stay owed forever
            if self._holdings.give_up(fact):
                self._counts["values_too_large"] += 1
        if not (builder.values or owe_ack or heard_unconfirmed or heartbeat):
            return None
        self._meter.packet(room, filled.state_bytes)
        counts = self._counts
        counts["values_sent"] += filled.sent
        counts["values_relayed"] += filled.relayed
        counts["values_resent"] += filled.resent
        counts["bundles_sent"] += filled.bundles
        packet = builder.finish()
        self._record_sent(builder, now_s)
        counts["packets_sent"] += 1
        counts["bytes_sent"] += len(packet)
        if builder.has_interests:
            counts["interests_sent"] += 1
        if not builder.values:
            counts["heartbeats_sent"] += 1
        return packet

    def peers_heard(self) -> dict[str, float]:
        """Peer vehicle id -> mission time of the last authentic packet heard from it."""
        return {
            name: p.last_heard_s for name, p in self._peers.items() if p.last_heard_s is not None
        }

    def backlog(self, now_s: float) -> LinkBacklog:
        """What the link still owes each peer, and whether it is busy (see the class doc)."""
        self._tick(now_s)
        return link_backlog(self._peers.values(), self._meter, self._now_s or now_s,
                            live_s=self.peer_live_s, high_water_values=self.high_water_values)

    def stats(self) -> dict[str, Any]:
        """Counters: packets sent/received/dropped (by reason), bytes, values sent/received."""
        out: dict[str, Any] = dict(self._counts)
        out["dropped"] = dict(self._dropped)
        out["packets_dropped"] = sum(self._dropped.values())
        out["candidates"] = len(self._index.candidates)
        out["relay"] = self.relay
        out["slot_interval_s"] = self._meter.slot_interval_s
        out["peers"] = peer_stats(self._peers.values(), self.backlog(self._now_s or 0.0))
        return out

    # --- receiving --------------------------------------------------------------

    def _drop(self, reason: str) -> None:
        self._dropped[reason] = self._dropped.get(reason, 0) + 1

    def _accept(self, packet: Packet, now_s: float) -> list[PropertyValue]:
        source = packet.source
        if source == self._vehicle:
            self._drop("own_source")
            return []
        if self._roster and source not in self._roster:
            self._drop("unknown_source")
            return []
        if self.max_packet_age_s is not None and abs(now_s - packet.base_time_s) > (
            self.max_packet_age_s
        ):
            self._drop("stale")
            return []
        peer = self._peers.get(source)
        if peer is None:
            peer = self._add_peer(source)
        if not peer.window.is_fresh(packet.packet_seq):
            self._drop("replay")
            return []
        peer.window.record(packet.packet_seq)
        peer.last_heard_s = now_s
        if peer.first_heard_s is None:
            peer.first_heard_s = now_s
        if self._on_heard is not None:
            self._on_heard(source, packet.packet_seq, now_s)
        self._counts["packets_received"] += 1
        new_interests = packet.interests is not None and (
            interest_hash(packet.interests) != peer.interest_hash)
        if packet.interests is not None and new_interests:
            peer.interests = packet.interests
            peer.interest_hash = interest_hash(packet.interests)
            self._holdings.rebuild(peer)
        for ack in packet.acks:
            self._take_ack(peer, ack, now_s)
        if self.repair and (new_interests or packet.values):
            peer.ack_owed(self.ack_repeats)
        return self._take_values(packet, peer)

    def _take_ack(self, peer: PeerState, ack: AckEntry, now_s: float) -> None:
        if ack.peer == self._vehicle:
            peer.confirms_my_interests = ack.interest_hash == short_hash(self._interest_hash)
            if self._next_seq is not None and self._first_seq is not None:
                self._counts["packets_lost_reported"] += report_on_us(
                    peer, ack, now_s, self._sent, self._holdings, self._first_seq,
                    self._next_seq)
            return
        third = self._peers.get(ack.peer)
        if third is not None:
            report_on_other(peer, third, ack, now_s, self._heard, self._holdings)

    def _take_values(self, packet: Packet, peer: PeerState) -> list[PropertyValue]:
        change = IndexChange()
        fresh: list[PropertyValue] = []
        carried: list[PropertyValue] = []
        counts = self._counts
        now_s = self._now_s or 0.0
        latest_ok_s = None if self.max_future_s is None else now_s + self.max_future_s
        for item in packet.values:
            value = item.value
            fact = value.fact_id
            if latest_ok_s is not None and value.timestamp_s > latest_ok_s:
                counts["values_future"] += 1
                continue
            self._holdings.credit(peer, value)  # the sender holds what it sends
            if fact in self._index.candidates:
                self._relayed_s[fact] = now_s
            if value.source != peer.name and (
                (self._roster and value.source not in self._roster)
                or (value.source == self._vehicle and fact not in self._holdings.known)
            ):
                counts["values_bad_source"] += 1
                continue
            if item.entity_class is not None:
                self._holdings.learn_class(value.entity, item.entity_class)
            cls = item.entity_class or self._holdings.class_of(value.entity)
            if not matches_any(self._interests, value.entity, cls, value.prop):
                counts["values_declined"] += 1
                continue
            carried.append(value)
            if fact in self._holdings.known:
                counts["values_duplicate"] += 1
                continue
            self._holdings.note(value, change, now_s, False)
            fresh.append(value)
        self._heard.record(peer.name, packet.packet_seq, tuple(carried))
        counts["values_received"] += len(fresh)
        self._apply(change)
        for value in carried:
            if value.fact_id in self._index.candidates:
                self._carried_s[value.fact_id] = now_s
        return fresh

    def _tick(self, now_s: float) -> None:
        if self._now_s is None or now_s > self._now_s:
            self._now_s = now_s

    def _add_peer(self, name: str) -> PeerState:
        peer = self._peers[name] = PeerState(name)
        peer.want.classify = self._holdings.kind_of
        return peer

    def _apply(self, change: IndexChange) -> None:
        self._holdings.apply(change)
        for fact in change.removed:
            self._carried_s.pop(fact, None)
            self._relayed_s.pop(fact, None)

    # --- sending ----------------------------------------------------------------

    def _owes_interests(self) -> bool:
        return (not self.repair or not self._peers
                or any(not p.confirms_my_interests for p in self._peers.values()))

    def fits_packet(self, value: PropertyValue, entity_class: str | None,
                    max_bytes: int) -> bool:
        """True if ``value`` fits in an otherwise empty packet of ``max_bytes``; a value
        the wire cannot encode does not fit."""
        empty = PacketBuilder(key=self._key, source=self._vehicle,
                              packet_seq=self._next_seq or 0, base_time_s=value.timestamp_s,
                              interest_hash=self._interest_hash, max_bytes=max_bytes,
                              roster=self._roster)
        try:
            return empty.try_add(value, entity_class)
        except (WireError, KeyError, OverflowError):
            return False

    def _builder(self, now_s: float, max_bytes: int) -> PacketBuilder:
        if self._next_seq is None:
            # Packet numbers start at the boot time in ms: a restarted core numbers above
            # everything its previous life sent (fewer than 1000 packets per second).
            self._next_seq = self._first_seq = max(0, int(now_s * 1000))
        return PacketBuilder(
            key=self._key, source=self._vehicle, packet_seq=self._next_seq,
            base_time_s=now_s, interest_hash=self._interest_hash, max_bytes=max_bytes,
            roster=self._roster,
        )

    def _ack_entries(self) -> list[AckEntry]:
        return [
            AckEntry(p.name, p.window.highest_seq, p.window.missing_mask(), p.interest_hash)
            for p in sorted(self._peers.values(), key=lambda p: p.name)
            if p.window.highest_seq is not None
        ]

    def _record_sent(self, builder: PacketBuilder, now_s: float) -> None:
        assert self._next_seq is not None
        seq = self._next_seq
        self._next_seq += 1
        self._last_sent_s = now_s
        if builder.ack_count:
            for peer in self._peers.values():
                peer.ack_sent(seq)
        for value in builder.values:
            self._carried_s[value.fact_id] = now_s
        if not self.repair:  # sent once: taken as delivered wherever it was wanted
            for peer in self._peers.values():
                for value in builder.values:
                    if value.fact_id in peer.want:
                        self._holdings.credit(peer, value)
            return
        self._sent.record(seq, now_s, tuple(builder.values), self._peers.values())
