# Rule: the boundary between a vehicle's world-model service and its replication core.
# The core is sans-I/O: it is handed `now_s` and bytes, and returns bytes, facts and
# the time of its next timer. It never reads a clock, sleeps, or touches a socket.
"""The interface of the link sync core, as the service and both drivers see it."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

from wm_client.api import LinkBacklog
from wm_client.interest import Interest
from wm_client.model import PropertyValue


class LinkSync(Protocol):
    """Replicates PropertyValues to and from peers over a lossy broadcast link."""

    @property
    def vehicle(self) -> str:
        """This vehicle's id (the packet source id)."""
        ...

    def on_stored(self, values: Sequence[PropertyValue], now_s: float) -> None:
        """Tell the core about values now in the local store (written here or received).

        Called for local asserts, for values received from the link, and once at
        start-up with everything in the store, so that a restarted server resumes.
        """
        ...

    def set_local_interests(self, interests: Sequence[Interest], now_s: float) -> None:
        """What this vehicle wants from its peers; announced over the link."""
        ...

    def receive_packet(self, data: bytes, now_s: float) -> list[PropertyValue]:
        """Take one packet off the link; return the new values the store should keep.

        A packet that fails authentication, replays a sequence number, or does not
        decode is dropped and counted; it never raises.
        """
        ...

    def packet_to_send(self, now_s: float, max_bytes: int) -> bytes | None:
        """The packet to transmit in this vehicle's slot now (at most max_bytes), if any."""
        ...

    def peers_heard(self) -> dict[str, float]:
        """Peer vehicle id -> mission time of the last authentic packet heard from it."""
        ...

    def stats(self) -> dict[str, Any]:
        """Counters: packets sent/received/dropped (by reason), bytes, values sent/received."""
        ...

    def backlog(self, now_s: float) -> LinkBacklog:
        """What the link still owes each peer; ``busy`` above the high-water mark."""
        ...

    def fits_packet(self, value: PropertyValue, entity_class: str | None,
                    max_bytes: int) -> bool:
        """True if ``value`` (of an entity of ``entity_class``) fits in a packet of
        ``max_bytes`` that holds nothing else: False means no peer could ever get it."""
        ...
