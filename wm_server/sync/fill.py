# Rule: the order in which a packet is filled. Fresh values first (delivery priority, then
# wanted by the most peers, then oldest); then, in the space left, values still in flight
# (to the most peers, sent longest ago first): a free second chance on a lossy link.
"""Greedy packet filling from the per-peer send state."""

from __future__ import annotations

import heapq
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass

from wm_client.model import PropertyValue
from wm_client.vocabulary import PROPERTIES_BY_NAME
from wm_server.sync.codec import PacketBuilder
from wm_server.sync.peers import FactId, PeerState
from wm_server.sync.wire import WireError

MAX_ADD_FAILURES = 4  # stop scanning after this many values in a row did not fit
MIN_VALUE_BYTES = 4  # prop, value, dt, dseq: no value takes less; stop with less room


@dataclass(slots=True)
class FillCounts:
    """What one fill put in the packet."""

    sent: int = 0
    resent: int = 0
    unencodable: int = 0


def priority(value: PropertyValue) -> int:
    """The send priority of a value's property (lower goes first)."""
    term = PROPERTIES_BY_NAME.get(value.prop)
    return term.priority if term is not None else 99


def fill_packet(
    builder: PacketBuilder,
    peers: Iterable[PeerState],
    candidates: Mapping[FactId, PropertyValue],
    class_of: Callable[[str], str | None],
    *,
    redundant: bool,
) -> FillCounts:
    """Add values to ``builder`` while they fit, in the order described above."""
    fresh: dict[FactId, int] = {}
    again: dict[FactId, tuple[int, int]] = {}
    for peer in peers:
        for fact in peer.pending():
            fresh[fact] = fresh.get(fact, 0) + 1
        for fact, seq in peer.inflight.items():
            count, oldest = again.get(fact, (0, seq))
            again[fact] = (count + 1, min(seq, oldest))
    counts = FillCounts()
    order = [((priority(candidates[f]), -n, f[1]), f) for f, n in fresh.items()]
    _add_all(builder, _in_order(order), candidates, class_of, counts, resend=False)
    if redundant:
        rest = [((-n, oldest, f[1]), f) for f, (n, oldest) in again.items() if f not in fresh]
        _add_all(builder, _in_order(rest), candidates, class_of, counts, resend=True)
    return counts


def _in_order(keyed: list[tuple[tuple[int, int, int], FactId]]) -> Iterator[FactId]:
    """Facts by ascending key, sorted lazily: a packet takes only the first few dozen."""
    heapq.heapify(keyed)
    while keyed:
        yield heapq.heappop(keyed)[1]


def _add_all(
    builder: PacketBuilder,
    facts: Iterable[FactId],
    candidates: Mapping[FactId, PropertyValue],
    class_of: Callable[[str], str | None],
    counts: FillCounts,
    *,
    resend: bool,
) -> None:
    failures = 0
    for fact in facts:
        value = candidates[fact]
        try:
            added = builder.try_add(value, class_of(value.entity))
        except (WireError, KeyError, OverflowError):
            counts.unencodable += 1
            continue
        if added:
            failures = 0
            if resend:
                counts.resent += 1
            else:
                counts.sent += 1
        else:
            failures += 1
        if failures >= MAX_ADD_FAILURES or builder.max_bytes - builder.size_bytes < (
            MIN_VALUE_BYTES
        ):
            return
