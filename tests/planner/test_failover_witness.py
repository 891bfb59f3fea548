# Rule: a standby allocator claims the lead only when a majority of the team was heard
# through the leader's silence. Written as the attack found by random long cuts (seed
# 51979, greedy, PER 0.8, iauv1 cut off 1260.6-3090.6 s): the cut-off standby learnt a
# shorter threshold for the leader than for iauv2, suspected only the leader, counted
# itself in touch with a majority, claimed, and as its own leader wrote a result the
# others then repeated. One world model, liveness views set by the test.
"""LeadershipAllocator: no claim from a standby cut off from everyone."""

from __future__ import annotations

import random

from planner.allocator import Allocator
from planner.failover import LeadershipAllocator
from planner.leadership import read_claims
from tests.planner.conftest import add_vehicle
from wm_client.api import PeerLiveness
from wm_client.clock import ManualClock
from wm_client.local import LocalClient
from wm_server.service import WorldModelService
from wm_server.store.memory import MemoryStore

Z = 10.0
LEADER_THRESHOLD_S, PEER_THRESHOLD_S = 100.0, 1000.0


class _Client(LocalClient):
    def __init__(self) -> None:
        super().__init__(WorldModelService("iauv1", MemoryStore(), clock=ManualClock(),
                                           max_future_s=None))
        self.views: list[PeerLiveness] = []

    def liveness(self) -> list[PeerLiveness]:
        return list(self.views)


def _standby() -> tuple[_Client, LeadershipAllocator]:
    wm = _Client()
    add_vehicle(wm, "sauv1", "SearchAUV", "search allocation", (0.0, 0.0, Z))
    for name in ("iauv1", "iauv2"):
        add_vehicle(wm, name, "InspectionAUV", "inspection classification allocation",
                    (0.0, 0.0, Z))
    allocator = Allocator("iauv1", "efficient", random.Random(0), replan_period_s=60.0)
    return wm, LeadershipAllocator("iauv1", allocator, default_leader="sauv1",
                                   check_period_s=10.0)


def _view(peer: str, last_s: float, now_s: float, threshold_s: float) -> PeerLiveness:
    silence = now_s - last_s
    return PeerLiveness(peer, last_s, silence, 50, 10, 0.2, threshold_s, silence > threshold_s)


def test_a_standby_cut_off_from_all_claims_nothing_though_only_the_leader_is_suspected():
    wm, standby = _standby()
    cut_s = 100.0
    for t in range(0, 600, 10):
        heard_s = min(float(t), cut_s)
        wm.views = [_view("sauv1", heard_s, float(t), LEADER_THRESHOLD_S),
                    _view("iauv2", heard_s, float(t), PEER_THRESHOLD_S)]
        standby.step(float(t), wm)
    assert [v.peer for v in wm.views if v.suspected] == ["sauv1"]
    assert standby.takeovers == [] and read_claims(wm) == []


def test_a_standby_that_hears_the_rest_of_the_team_takes_over_from_a_lost_leader():
    wm, standby = _standby()
    lost_s = 100.0
    for t in range(0, 600, 10):
        wm.views = [_view("sauv1", min(float(t), lost_s), float(t), LEADER_THRESHOLD_S),
                    _view("iauv2", float(t), float(t), PEER_THRESHOLD_S)]
        standby.step(float(t), wm)
    assert [term for _, term in standby.takeovers] == [1]
    claimed_s = standby.takeovers[0][0]
    assert lost_s + LEADER_THRESHOLD_S < claimed_s <= lost_s + LEADER_THRESHOLD_S + 20.0
    assert [c.vehicle for c in read_claims(wm)] == ["iauv1"]
