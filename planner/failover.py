# Rule: every allocation-capable vehicle may run an allocator; only the leader of the
# highest term it knows allocates, the others stand by. A standby that suspects the
# leader (and every vehicle before it in succession order), and has heard a majority
# of the team through the leader's silence, claims the next term and
# rebuilds the plan from its own replica; a leader that learns of a higher term stands
# down. Written only against WorldModel: no I/O, no clock.
"""LeadershipAllocator: an Allocator that leads or stands by, by term."""

from __future__ import annotations

import math

from planner.allocator import RETRY_S, Allocator
from planner.knowledge import read_vehicles
from planner.leadership import (
    ALLOCATION_CAPABILITY,
    claim_leadership,
    current_leader,
    read_claims,
    should_take_over,
    suspected_peers,
    writer_terms,
)
from planner.witness import SilenceWitness
from wm_client.api import LinkBusy, RequestTimeout, ServerUnreachable, WorldModel


class LeadershipAllocator:
    """Runs ``allocator`` while this vehicle leads; otherwise watches for a failed leader
    and claims the next term when it is the successor (see ``should_take_over``).

    ``vehicle`` is this vehicle's bare id, ``default_leader`` the scenario's leader (term
    0). A standby re-checks every ``check_period_s``; ``takeovers`` lists the terms this
    vehicle claimed as ``(mission time, term)``.
    """

    def __init__(self, vehicle: str, allocator: Allocator, *, default_leader: str,
                 check_period_s: float) -> None:
        if not math.isfinite(check_period_s) or check_period_s <= 0:
            raise ValueError(f"check_period_s must be > 0, got {check_period_s}")
        self.vehicle = vehicle
        self.allocator = allocator
        self.default_leader = default_leader
        self.check_period_s = float(check_period_s)
        self.takeovers: list[tuple[float, int]] = []
        self.pressure = allocator.pressure
        self.leading = False
        self.errors = 0
        self._witness = SilenceWitness()

    def step(self, now_s: float, wm: WorldModel) -> float:
        """Lead (allocate) or stand by at ``now_s``; return when to be stepped next."""
        try:
            claims = read_claims(wm)
            leader = current_leader(claims, self.default_leader)
            if leader.vehicle != self.vehicle:
                self.leading = False
                views = wm.liveness()
                self._witness.observe(now_s, views)
                suspected = suspected_peers(views)
                candidates = {v.entity.split("/", 1)[1] for v in read_vehicles(wm).values()
                              if ALLOCATION_CAPABILITY in v.capabilities} | {self.vehicle}
                if not should_take_over(self.vehicle, leader.vehicle, candidates, suspected,
                                        len(views) + 1) or leader.vehicle not in \
                        self._witness.witnessed(now_s, views, {leader.vehicle}):
                    # a leader's silence counts only if a majority was heard through it: a
                    # standby cut off from all must not claim (``planner.witness``)
                    return now_s + self.check_period_s
                term = max([c.term for c in claims], default=0) + 1
                claim_leadership(wm, now_s, self.vehicle, term)
                self.takeovers.append((now_s, term))
                claims = read_claims(wm)
            self.leading = True
            terms = writer_terms(claims, self.default_leader)
            self.allocator.terms = terms if len(terms) > 1 else None
        except (ServerUnreachable, RequestTimeout, LinkBusy):
            self.errors += 1
            return now_s + RETRY_S
        return min(self.allocator.step(now_s, wm), now_s + self.check_period_s)
