# Rule: what this vehicle knows about one peer: what it asked for, what we heard from it,
# and which of our own values it holds or still needs. Pure bookkeeping, no I/O.
"""Per-peer replication state of the sync core."""

from __future__ import annotations

from dataclasses import dataclass, field

from wm_client.interest import Interest, matches_any
from wm_server.sync.replay import ReceiveWindow

FactId = tuple[str, int]


@dataclass(slots=True)
class PeerState:
    """One peer, as seen from this vehicle.

    ``want``: our candidate facts that match the peer's interests and that it is not known
    to hold. ``inflight``: facts of ``want`` sent in a packet (its seq) whose fate the peer
    has not yet reported. ``held``: our facts the peer acknowledged (stored or declined).
    """

    name: str
    interests: tuple[Interest, ...] | None = None
    interest_hash: int = 0
    window: ReceiveWindow = field(default_factory=ReceiveWindow)
    last_heard_s: float | None = None
    held: set[FactId] = field(default_factory=set)
    want: set[FactId] = field(default_factory=set)
    inflight: dict[FactId, int] = field(default_factory=dict)
    confirms_my_interests: bool = False
    owes_ack: bool = False
    ack_carried_from: int | None = None  # our first packet seq carrying the owed ack
    ack_sends_left: int = 0

    def ack_owed(self, repeats: int) -> None:
        """The peer sent something that needs acknowledging: carry acks until it has heard."""
        self.owes_ack = True
        self.ack_carried_from = None
        self.ack_sends_left = repeats

    def ack_sent(self, seq: int) -> None:
        """Our packet ``seq`` carried an ack for this peer."""
        if self.owes_ack:
            if self.ack_carried_from is None:
                self.ack_carried_from = seq
            self.ack_sends_left -= 1
            if self.ack_sends_left <= 0:
                self.owes_ack = False

    def heard_our(self, highest_seq: int) -> None:
        """The peer reports having heard our packets up to ``highest_seq``."""
        if self.ack_carried_from is not None and highest_seq >= self.ack_carried_from:
            self.owes_ack = False

    def wants(self, entity: str, entity_class: str | None, prop: str) -> bool:
        """True if the peer's interests (as we hold them) match this value."""
        return self.interests is not None and matches_any(
            self.interests, entity, entity_class, prop
        )

    def pending(self) -> set[FactId]:
        """Facts the peer wants that are not in flight to it."""
        return self.want.difference(self.inflight)

    def mark_held(self, fact: FactId) -> None:
        """The peer acknowledged ``fact``."""
        self.held.add(fact)
        self.want.discard(fact)
        self.inflight.pop(fact, None)

    def mark_lost(self, fact: FactId, packet_seq: int) -> None:
        """The packet ``packet_seq`` carrying ``fact`` did not reach the peer."""
        if self.inflight.get(fact) == packet_seq:
            del self.inflight[fact]
