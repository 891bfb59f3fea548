# Rule: the leaderless method. Each inspection vehicle runs one side of a consensus-based
# bundle auction (CBBA: Choi, Brunet and How, IEEE T-RO 2009) against its own world model:
# its bids are its own replicated facts (``task/N bid`` from this vehicle), every vehicle
# derives the same winner of a task from the bids it holds, and the world model's
# replication is the consensus medium. Pure: no I/O, no clock; time and liveness come in.
"""CBBA over the world model: bundle building, bid warping, release on outbid."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

from planner.tsp import distance_m
from wm_client.api import LinkBusy, WorldModel
from wm_client.model import EntityRef, NewValue, PropertyValue
from wm_server.sync.wire import NUMBER_RESOLUTION

WITHDRAWN = -1.0
"""The bid a vehicle writes when it releases a task (any bid <= 0 never wins)."""
DEFAULT_REWARD_M = 1000.0
"""A task's value in metres of travel: a bid is the reward less the marginal detour."""
DEFAULT_MAX_BUNDLE = 8
_BID_SCALE = round(1 / NUMBER_RESOLUTION)


def wire_bid(value: float) -> float:
    """``value`` as every peer will read it: the link carries floats in units of
    ``NUMBER_RESOLUTION``, so a bid is written at that resolution, or the writer would
    compare its own unrounded bid against the others' rounded copies and two vehicles
    could each find their own bid the highest."""
    return round(value * _BID_SCALE) / _BID_SCALE


def newest_per_source(values: Sequence[PropertyValue], accepts: Callable[[object], bool]
                      ) -> dict[str, PropertyValue]:
    """Writer (bare id) -> its newest value (by timestamp, then seq) among ``values`` whose
    value ``accepts``; the others are ignored (a peer's malformed write)."""
    newest: dict[str, PropertyValue] = {}
    for pv in values:
        if not accepts(pv.value):
            continue
        old = newest.get(pv.source)
        if old is None or (pv.timestamp_s, pv.seq) > (old.timestamp_s, old.seq):
            newest[pv.source] = pv
    return newest


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def newest_bid_values(values: Sequence[PropertyValue]) -> dict[str, PropertyValue]:
    """Bidder (bare id) -> its newest ``bid`` value (the fact) among a task's values."""
    return newest_per_source(values, _is_number)


def latest_bids(values: Sequence[PropertyValue]) -> dict[str, float]:
    """Bidder (bare id) -> its newest bid among a task's ``bid`` values."""
    return {source: float(pv.value)  # type: ignore[arg-type]
            for source, pv in newest_bid_values(values).items()}


def winning_bid(values: Sequence[PropertyValue], ignore: frozenset[str] = frozenset()
                ) -> PropertyValue | None:
    """The winning bid's value (the fact that gives the task to its bidder), if any."""
    newest = newest_bid_values(values)
    bidder = winner({b: float(pv.value) for b, pv in newest.items()},  # type: ignore[arg-type]
                    ignore)
    return None if bidder is None else newest[bidder]


def winner(bids: Mapping[str, float], ignore: frozenset[str] = frozenset()) -> str | None:
    """The highest positive bid's bidder (ties: the lowest vehicle id), ``ignore`` left out."""
    best: tuple[float, str] | None = None
    for bidder, value in bids.items():
        if bidder in ignore or not (value > 0 and math.isfinite(value)):
            continue
        if best is None or value > best[0] or (value == best[0] and bidder < best[1]):
            best = (value, bidder)
    return None if best is None else best[1]


def _insertion(here: tuple[float, ...], path: Sequence[tuple[float, ...]],
               point: tuple[float, ...]) -> tuple[float, int]:
    """Cheapest detour of adding ``point`` to the open path from ``here`` and where."""
    stops = [here, *path]
    best = (distance_m(stops[-1], point), len(path))
    for i in range(len(path)):
        detour = (distance_m(stops[i], point) + distance_m(point, stops[i + 1])
                  - distance_m(stops[i], stops[i + 1]))
        if detour < best[0]:
            best = (detour, i)
    return best


class AuctionBidder:
    """One vehicle's bundle and bids.

    ``update`` runs one CBBA round on what the world model holds: the consensus phase
    (a task of the bundle won by another live bidder is released together with every
    task added after it, as their bids assumed it) and the bundle phase (greedily add
    the task with the best warped bid that beats every other live bid). A bid is
    ``reward_m`` minus the marginal detour of inserting the task into the path, warped
    to at most the bundle's previous bid (diminishing marginal gain, which CBBA's
    convergence needs; Johnson et al. 2012). It returns the path to fly.

    ``promised`` targets are never added: this vehicle's written vote names another
    bidder's current bid on them (``planner.consensus``), and a vote is a promise not
    to outbid it; without that promise two vehicles could each start a task on the
    other's stale vote.
    """

    def __init__(self, vehicle: str, *, reward_m: float = DEFAULT_REWARD_M,
                 max_bundle: int = DEFAULT_MAX_BUNDLE) -> None:
        if not math.isfinite(reward_m) or reward_m <= 0:
            raise ValueError(f"reward_m must be > 0, got {reward_m}")
        if max_bundle < 1:
            raise ValueError(f"max_bundle must be >= 1, got {max_bundle}")
        self.vehicle = vehicle
        self.reward_m = float(reward_m)
        self.max_bundle = max_bundle
        self.bundle: list[str] = []  # target ids, in the order they were added
        self.path: list[str] = []  # the same targets, in the order to visit them
        self._my_bids: dict[str, float] = {}
        self._written: dict[str, float] = {}  # the bids the world model holds from us
        self.bids_written = 0
        self.releases = 0

    def update(self, now_s: float, wm: WorldModel, here: tuple[float, ...],
               open_targets: Mapping[str, tuple[float, ...]],
               ignore: frozenset[str], locked: frozenset[str] = frozenset(),
               promised: frozenset[str] = frozenset()) -> list[str]:
        """One round at ``now_s``; ``open_targets``: unclassified targets this vehicle may
        take, with positions; ``ignore``: bidders given up on; ``locked``: open targets
        this vehicle has started inspecting (kept whatever the bids say: an inspection
        under way is not handed over); ``promised``: targets it must not outbid on (see
        the class doc). Returns the path."""
        bids = {t: latest_bids(wm.history(_task(t), "bid")) for t in open_targets}
        before = (list(self.bundle), list(self.path), dict(self._my_bids))
        writes: dict[str, float] = {}
        for target in locked:
            if target not in self.bundle:
                self.bundle.insert(0, target)
                self.path.insert(0, target)
                self._my_bids.setdefault(target, self.reward_m)
        # consensus: the first bundle task lost (or no longer open) releases the rest;
        # the lost one is not bid on again this round (a vehicle flying closer would
        # always outbid the winner it just lost to: a bidding war, never a consensus)
        lost: set[str] = set()
        for index, target in enumerate(self.bundle):
            if target in locked:
                continue
            if target not in open_targets or winner(bids[target], ignore) != self.vehicle:
                lost.add(target)
                for released in self.bundle[index:]:
                    self.releases += 1
                    if self._my_bids.get(released, 0.0) > 0:
                        writes[released] = WITHDRAWN
                kept = set(self.bundle[:index])
                self.bundle = self.bundle[:index]
                self.path = [t for t in self.path if t in kept]
                break
        # bundle building
        while len(self.bundle) < self.max_bundle:
            best: tuple[float, str, int] | None = None
            ceiling = self._my_bids[self.bundle[-1]] if self.bundle else math.inf
            for target in sorted(open_targets):
                if target in self.bundle or target in promised or target in lost:
                    continue
                detour, slot = _insertion(here, [open_targets[t] for t in self.path],
                                          open_targets[target])
                score = wire_bid(min(self.reward_m - detour, ceiling))
                if score <= 0:
                    continue
                others = {b: v for b, v in bids[target].items() if b != self.vehicle}
                rival = winner(others, ignore)
                if rival is not None and (others[rival] > score or (
                        others[rival] == score and rival < self.vehicle)):
                    continue
                if best is None or score > best[0]:
                    best = (score, target, slot)
            if best is None:
                break
            score, target, slot = best
            self.bundle.append(target)
            self.path.insert(slot, target)
            self._my_bids[target] = score
            bids[target] = {**bids[target], self.vehicle: score}
            writes[target] = score
        try:
            self._write(now_s, wm, writes)
        except LinkBusy:
            # nothing was written: the round never happened (else the next round would
            # take its unwritten bids for lost and withdraw them, loading a full link)
            self.bundle, self.path, self._my_bids = before
            raise
        return list(self.path)

    def winner(self, wm: WorldModel, target: str, ignore: frozenset[str]) -> str | None:
        """Who holds the winning bid on ``target`` in this vehicle's world model, if anyone."""
        return winner(latest_bids(wm.history(_task(target), "bid")), ignore)

    def _write(self, now_s: float, wm: WorldModel, writes: Mapping[str, float]) -> None:
        values: list[NewValue] = []
        written: dict[str, float] = {}
        for target in sorted(writes):
            value = writes[target]
            if self._written.get(target) == value:
                continue
            task = _task(target)
            if wm.latest(task, "type") is None:
                values += [NewValue(task, "type", "InspectionTask", now_s),
                           NewValue(task, "target", EntityRef(target), now_s)]
            values.append(NewValue(task, "bid", value, now_s))
            written[target] = value
        for target, value in writes.items():
            self._my_bids[target] = value
        if values:
            wm.assert_values(values)  # LinkBusy: nothing written, update() rolls back
            self._written.update(written)
            self.bids_written += len(written)


def _task(target: str) -> str:
    return "task/" + target.split("/", 1)[1]
