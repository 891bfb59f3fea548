# Rule: the pure rules of leadership and of the auction, on hand-made knowledge: no
# simulator, no clock. Each test states the rule it pins.
"""Leadership claims and succession; CBBA winners, release and bundle building."""

from __future__ import annotations

from planner.auction import WITHDRAWN, AuctionBidder, latest_bids, winner
from planner.leadership import (
    Claim,
    current_leader,
    given_up_peers,
    newest_plan_value,
    released_peers,
    should_take_over,
    successors,
    writer_terms,
)
from wm_client.api import PeerLiveness
from wm_client.model import EntityRef, PropertyValue


def _pv(entity: str, prop: str, value: object, t: float, source: str, seq: int = 1
        ) -> PropertyValue:
    return PropertyValue(entity, prop, value, t, source, seq)  # type: ignore[arg-type]


def test_highest_term_leads_and_ties_go_to_the_lowest_id():
    assert current_leader([], "sauv1") == Claim(0, "sauv1", 0.0)
    claims = [Claim(1, "iauv2", 10.0), Claim(1, "iauv1", 12.0)]
    assert current_leader(claims, "sauv1").vehicle == "iauv1"
    assert current_leader([*claims, Claim(2, "iauv2", 20.0)], "sauv1").vehicle == "iauv2"
    assert writer_terms(claims, "sauv1") == {"sauv1": 0, "iauv1": 1, "iauv2": 1}


def test_the_newest_plan_is_the_highest_writer_term_not_the_newest_value():
    terms = {"sauv1": 0, "iauv1": 1}
    old_leader_late = _pv("task/1", "assignee", EntityRef("vehicle/iauv2"), 900.0, "sauv1")
    new_leader = _pv("task/1", "assignee", EntityRef("vehicle/iauv1"), 800.0, "iauv1")
    assert newest_plan_value([old_leader_late, new_leader], terms) is new_leader


def test_succession_order_and_the_majority_guard():
    assert successors(["sauv1", "iauv1", "iauv2"], "sauv1") == ["iauv1", "iauv2"]
    assert successors(["sauv1", "iauv1", "iauv2"], "iauv1") == ["iauv2", "sauv1"]
    team = ["sauv1", "iauv1", "iauv2"]
    assert should_take_over("iauv1", "sauv1", team, frozenset({"sauv1"}), 3)
    assert not should_take_over("iauv2", "sauv1", team, frozenset({"sauv1"}), 3)
    # iauv2 cut off from everyone: suspects both, but hears no majority
    assert not should_take_over("iauv2", "sauv1", team, frozenset({"sauv1", "iauv1"}), 3)
    assert not should_take_over("iauv1", "sauv1", team, frozenset(), 3)


def test_given_up_needs_the_guard_beyond_the_threshold():
    view = PeerLiveness("iauv2", 100.0, 90.0, 10, 1, 0.1, 60.0, True)
    assert given_up_peers([view], 20.0) == {"iauv2"}
    assert given_up_peers([view], 40.0) == frozenset()


def test_released_one_inspection_after_being_given_up_and_not_before_the_takeover_silence():
    # suspected after 60 s, given up 20 s later; released 30 s (an inspection) after that,
    # and with a takeover silence only once the peer has been silent that long
    def view(silence_s: float) -> PeerLiveness:
        return PeerLiveness("iauv2", 0.0, silence_s, 10, 1, 0.1, 60.0, True)
    assert released_peers([view(109.0)], 20.0, 30.0) == frozenset()
    assert released_peers([view(110.0)], 20.0, 30.0) == {"iauv2"}
    assert released_peers([view(110.0)], 20.0, 30.0, takeover_after_s=1200.0) == frozenset()
    assert released_peers([view(1199.0)], 20.0, 30.0, takeover_after_s=1200.0) == frozenset()
    assert released_peers([view(1200.0)], 20.0, 30.0, takeover_after_s=1200.0) == {"iauv2"}
    assert released_peers([view(109.0)], 20.0, 30.0, takeover_after_s=50.0) == frozenset()
    heard_again = PeerLiveness("iauv2", 2000.0, 5000.0, 10, 1, 0.1, 60.0, False)
    assert released_peers([heard_again], 20.0, 30.0, 1200.0) == frozenset()


def test_winner_is_the_highest_positive_live_bid():
    bids = {"iauv1": 900.0, "iauv2": 950.0, "iauv3": WITHDRAWN}
    assert winner(bids) == "iauv2"
    assert winner(bids, frozenset({"iauv2"})) == "iauv1"
    assert winner({"iauv2": 5.0, "iauv1": 5.0}) == "iauv1"
    assert winner({"iauv1": WITHDRAWN}) is None
    values = [_pv("task/1", "bid", 900.0, 10.0, "iauv1", 1),
              _pv("task/1", "bid", WITHDRAWN, 20.0, "iauv1", 2)]
    assert latest_bids(values) == {"iauv1": WITHDRAWN}


class _FakeWM:
    """Just enough WorldModel for the bidder: bid history and asserts."""

    vehicle = "iauv1"

    def __init__(self) -> None:
        self.values: list[PropertyValue] = []
        self.seq = 0

    def history(self, entity: str, prop: str, start_s: float | None = None,
                end_s: float | None = None) -> list[PropertyValue]:
        return [v for v in self.values if v.entity == entity and v.prop == prop]

    def latest(self, entity: str, prop: str) -> PropertyValue | None:
        found = self.history(entity, prop)
        return found[-1] if found else None

    def assert_values(self, values: list) -> list:  # type: ignore[type-arg]
        for nv in values:
            self.seq += 1
            self.values.append(_pv(nv.entity, nv.prop, nv.value, nv.timestamp_s, "iauv1",
                                   self.seq))
        return []


def test_bundle_building_bids_warped_and_release_on_outbid():
    wm = _FakeWM()
    bidder = AuctionBidder("iauv1", max_bundle=3)
    targets = {"target/1": (10.0, 0.0, 0.0), "target/2": (20.0, 0.0, 0.0),
               "target/3": (30.0, 0.0, 0.0)}
    path = bidder.update(0.0, wm, (0.0, 0.0, 0.0), targets, frozenset())  # type: ignore[arg-type]
    assert path == ["target/1", "target/2", "target/3"]
    bids = [latest_bids(wm.history(f"task/{i}", "bid"))["iauv1"] for i in (1, 2, 3)]
    assert bids == sorted(bids, reverse=True)  # diminishing marginal gain
    # iauv2 outbids us on target/2: it and everything added after it are released
    wm.values.append(_pv("task/2", "bid", 5000.0, 1.0, "iauv2", 1))
    path = bidder.update(2.0, wm, (0.0, 0.0, 0.0), targets, frozenset())  # type: ignore[arg-type]
    assert "target/2" not in path and "target/1" in path
    assert latest_bids(wm.history("task/2", "bid"))["iauv1"] == WITHDRAWN
    # once iauv2 is given up on, its bid no longer counts and we bid again
    path = bidder.update(3.0, wm, (0.0, 0.0, 0.0), targets,  # type: ignore[arg-type]
                         frozenset({"iauv2"}))
    assert "target/2" in path
