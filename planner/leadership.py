# Rule: who allocates is world-model knowledge. A vehicle claims leadership by writing
# (mission/main leader itself, term N); the scenario's leader holds term 0 without
# writing anything. Every reader derives the same leader from the claims it holds: the
# highest term, ties to the lowest vehicle id. Liveness (local) decides only *when* a
# standby claims; the successor order is fixed. Pure: reads and writes through ``wm``.
"""Leadership with terms: claims, the current leader, the successor rule, plan epochs."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from wm_client.api import PeerLiveness, WorldModel
from wm_client.model import EntityRef, NewValue, PropertyValue

MISSION = "mission/main"
ALLOCATION_CAPABILITY = "allocation"


@dataclass(frozen=True, slots=True, order=True)
class Claim:
    """A leadership claim: ``vehicle`` (bare id) leads from ``since_s`` in ``term``."""

    term: int
    vehicle: str
    since_s: float


def read_claims(wm: WorldModel) -> list[Claim]:
    """Every leadership claim ``wm`` holds (the history of ``mission/main term``)."""
    claims = []
    for pv in wm.history(MISSION, "term"):
        if isinstance(pv.value, int) and not isinstance(pv.value, bool) and pv.value > 0:
            claims.append(Claim(pv.value, pv.source, pv.timestamp_s))
    return claims


def current_leader(claims: Iterable[Claim], default_leader: str) -> Claim:
    """The leader by (term, lowest vehicle id); the default leader holds term 0."""
    best = Claim(0, default_leader, 0.0)
    for claim in claims:
        if claim.term > best.term or (claim.term == best.term and claim.vehicle < best.vehicle):
            best = claim
    return best


def writer_terms(claims: Iterable[Claim], default_leader: str) -> dict[str, int]:
    """Vehicle (bare id) -> the highest term it claimed (the default leader: at least 0)."""
    terms = {default_leader: 0}
    for claim in claims:
        terms[claim.vehicle] = max(terms.get(claim.vehicle, -1), claim.term)
    return terms


def newest_plan_value(values: Sequence[PropertyValue], terms: Mapping[str, int]
                      ) -> PropertyValue | None:
    """The value of the newest plan among a task's ``assignee`` values: highest writer
    term, then newest. Only leaders' values count (an unknown writer ranks lowest)."""
    best: PropertyValue | None = None
    best_key: tuple[int, float, str, int] | None = None
    for pv in values:
        key = (terms.get(pv.source, -1), pv.timestamp_s, pv.source, pv.seq)
        if best_key is None or key > best_key:
            best, best_key = pv, key
    return best


def successors(candidates: Iterable[str], leader: str) -> list[str]:
    """Allocation-capable vehicles in succession order after ``leader``: sorted by id,
    starting after the leader and wrapping round (the leader itself excluded)."""
    ordered = sorted(set(candidates) - {leader})
    after = [v for v in ordered if v > leader]
    before = [v for v in ordered if v < leader]
    return after + before


def suspected_peers(views: Iterable[PeerLiveness]) -> frozenset[str]:
    """The peers a liveness view suspects."""
    return frozenset(v.peer for v in views if v.suspected)


def given_up_peers(views: Iterable[PeerLiveness], guard_s: float) -> frozenset[str]:
    """Peers suspected for at least ``guard_s`` beyond their threshold: their open work
    may go to others (the guard lets an executor that lost contact notice it first)."""
    return frozenset(v.peer for v in views
                     if v.suspected and v.silence_s >= v.suspect_after_s + guard_s)


def released_peers(views: Iterable[PeerLiveness], guard_s: float, inspection_s: float,
                   takeover_after_s: float = 0.0) -> frozenset[str]:
    """Peers given up on (see ``given_up_peers``) for one inspection longer, and silent
    for at least ``takeover_after_s``: whatever they started before they could notice
    their own isolation (their own suspicion takes as long as ours) is finished by now,
    so an inspection they had under way or a task promised to them may be taken over.

    A peer cut off, not dead, may still hold a result for it, and no silence tells the
    two apart (docs/resilience.md): ``takeover_after_s`` is the silence a cut-off peer is
    given to come back with it before the work is repeated (a dead peer's work then
    waits for that silence too)."""
    return frozenset(v.peer for v in views if v.suspected
                     and v.silence_s >= max(v.suspect_after_s + guard_s + inspection_s,
                                            takeover_after_s))


def should_take_over(me: str, leader: str, candidates: Iterable[str],
                     suspected: frozenset[str], team_size: int) -> bool:
    """True if ``me`` is the successor of a suspected ``leader``: every allocation-capable
    vehicle before ``me`` in succession order is suspected here too, and ``me`` still
    hears a majority of the ``team_size`` vehicles counting itself (a vehicle cut off
    from the team must not claim: it would only split the team)."""
    if me == leader or leader not in suspected:
        return False
    if 2 * (team_size - len(suspected)) <= team_size:
        return False
    for vehicle in successors(candidates, leader):
        if vehicle == me:
            return True
        if vehicle not in suspected:
            return False
    return False


def claim_leadership(wm: WorldModel, now_s: float, me: str, term: int) -> None:
    """Write this vehicle's claim to lead in ``term``."""
    wm.assert_values([
        NewValue(MISSION, "type", "Mission", now_s),
        NewValue(MISSION, "leader", EntityRef("vehicle/" + me), now_s),
        NewValue(MISSION, "term", term, now_s),
    ])
