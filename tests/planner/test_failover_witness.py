# Rule: a standby allocator claims the lead only when a majority of the team was heard
# through the leader's silence. Written as the attack found by random long cuts (seed
# 51979, greedy, PER 0.8, iauv1 cut off 1260.6-3090.6 s): the cut-off standby learnt a
# shorter threshold for the leader than for iauv2, suspected only the leader, counted
# itself in touch with a majority, claimed, and as its own leader wrote a result the
# others then repeated. Also: a leader that stands down judges the next silence only
# after watching the team for a threshold. One world model, liveness views set by the test.
"""LeadershipAllocator: no claim from a standby cut off from everyone."""

from __future__ import annotations

import random

from planner.allocator import Allocator
from planner.failover import LeadershipAllocator
from planner.leadership import claim_leadership, read_claims
from tests.planner.conftest import add_vehicle
from wm_client.api import PeerLiveness
from wm_client.clock import ManualClock
from wm_client.local import LocalClient
from wm_client.model import PropertyValue
from wm_server.service import WorldModelService
from wm_server.store.memory import MemoryStore

Z = 10.0
LEADER_THRESHOLD_S, PEER_THRESHOLD_S = 100.0, 1000.0


class _Client(LocalClient):
    def __init__(self) -> None:
        self.service = WorldModelService("iauv1", MemoryStore(), clock=ManualClock(),
                                         max_future_s=None)
        super().__init__(self.service)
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


def test_a_leader_that_stands_down_judges_the_new_leaders_silence_only_after_watching():
    # A leader does not watch liveness (it allocates). Standing down at T to a claim that
    # arrived late, from a leader already silent past its threshold, it cannot tell from
    # what it saw whether it was itself cut off meanwhile: the stretch it did not watch
    # counts as silence of every peer, so it claims only once it has heard the others for
    # a full threshold after T. Without that it would claim at T, on a silence it never
    # saw the rest of the team through.
    wm = _Client()
    for name in ("sauv1", "iauv2", "iauv3"):
        add_vehicle(wm, name, "InspectionAUV", "inspection allocation", (0.0, 0.0, Z))
    allocator = Allocator("iauv1", "efficient", random.Random(0), replan_period_s=60.0)
    me = LeadershipAllocator("iauv1", allocator, default_leader="sauv1", check_period_s=10.0)
    threshold_s, new_leader_last_s, stand_down_s = 100.0, 800.0, 1000.0

    def views(t: float) -> list[PeerLiveness]:
        return [_view("sauv1", min(t, new_leader_last_s), t, threshold_s),
                _view("iauv2", t, t, threshold_s), _view("iauv3", t, t, threshold_s)]

    wm.views = views(0.0)
    me.step(0.0, wm)  # a standby under sauv1 (term 0), watching everyone
    claim_leadership(wm, 10.0, "iauv1", 1)  # as if it had taken over for term 1
    for t in range(10, int(stand_down_s), 10):
        wm.views = views(float(t))
        me.step(float(t), wm)
        assert me.leading
    sauv1_claim = PropertyValue("mission/main", "term", 2, new_leader_last_s - 10.0,
                                "sauv1", 1)  # relayed to it only now
    wm.service.store.add([sauv1_claim])
    claimed_at = None
    for t in range(int(stand_down_s), int(stand_down_s + 3 * threshold_s), 10):
        wm.views = views(float(t))
        me.step(float(t), wm)
        if me.takeovers:
            claimed_at = me.takeovers[0][0]
            break
        assert not me.leading
    assert [v.peer for v in views(stand_down_s) if v.suspected] == ["sauv1"]
    assert claimed_at is not None, "it never claimed though it heard the team throughout"
    assert stand_down_s + threshold_s <= claimed_at <= stand_down_s + threshold_s + 20.0
    assert [term for _, term in me.takeovers] == [3]
