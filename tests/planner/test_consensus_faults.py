# Rule: the start rule and the result rule of planner.consensus under the faults the
# link makes, written as attacks: a vote that never arrives, a peer given up on (one we
# voted the task to, and one we did not), a vehicle cut off in the middle of an
# inspection whose task is taken over meanwhile, and bids at the link's resolution.
# Each vehicle has its own world model; values move between them only when the test
# delivers them, and each vehicle's liveness view is set by the test.
"""Votes under lost values, given-up peers, partitions; bids as the wire carries them."""

from __future__ import annotations

import random

from planner.actions import GoTo, Idle, Inspect
from planner.auction import WITHDRAWN, AuctionBidder
from planner.consensus import VOTE
from planner.executor import InspectionExecutor
from planner.leadership import claim_leadership
from tests.planner.conftest import add_target, add_vehicle
from wm_client.api import PeerLiveness
from wm_client.clock import ManualClock
from wm_client.local import LocalClient
from wm_client.model import EntityRef, NewValue, PropertyValue
from wm_client.vocabulary import PROPERTIES_BY_NAME
from wm_server.service import WorldModelService
from wm_server.store.memory import MemoryStore
from wm_server.sync.wire import quantise_value

Z = 10.0
TASK, TARGET = "task/1", "target/1"
SUSPECT_S, GUARD_S, INSPECTION_S = 40.0, 10.0, 30.0
TEAM = ("sauv1", "iauv1", "iauv2", "iauv3")


class _Client(LocalClient):
    """A world model whose liveness view the test sets (``heard`` / ``silent``)."""

    def __init__(self, vehicle: str) -> None:
        self.service = WorldModelService(vehicle, MemoryStore(), clock=ManualClock(),
                                         max_future_s=None)
        super().__init__(self.service)
        self.views: dict[str, PeerLiveness] = {}

    def liveness(self) -> list[PeerLiveness]:
        return list(self.views.values())

    def heard(self, peer: str, at_s: float) -> None:
        self.views[peer] = PeerLiveness(peer, at_s, 0.0, 10, 0, 0.0, SUSPECT_S, False)

    def hear_unsilenced(self, at_s: float) -> None:
        """Every peer not made silent by the test (``silent`` views count a suspicion) is
        heard at ``at_s``."""
        for peer, view in list(self.views.items()):
            if view.suspicions == 0:
                self.heard(peer, at_s)

    def silent(self, peer: str, since_s: float, now_s: float,
               threshold_s: float = SUSPECT_S) -> None:
        silence = now_s - since_s
        self.views[peer] = PeerLiveness(peer, since_s, silence, 10, 0, 0.0, threshold_s,
                                        silence > threshold_s, 1)

    def receive(self, values: list[PropertyValue]) -> None:
        self.service.store.add([pv for pv in values
                                if not self.service.store.contains(pv.source, pv.seq)])


class _Team:
    """A leader and three inspection vehicles, each with its own store and executor."""

    def __init__(self, method: str = "efficient", team: tuple[str, ...] = TEAM) -> None:
        self.team = team
        self.leader = _Client("sauv1")
        lead = self.leader
        add_vehicle(lead, "sauv1", "SearchAUV", "search allocation", (0.0, 0.0, Z))
        for name in team[1:]:
            add_vehicle(lead, name, "InspectionAUV", "inspection classification", (0.0, 0.0, Z))
        add_target(lead, 1, (0.0, 0.0, Z))
        lead.assert_values([NewValue(TASK, "type", "InspectionTask", 0.0),
                            NewValue(TASK, "target", EntityRef(TARGET), 0.0)])
        self.clients = {name: _Client(name) for name in team[1:]}
        self.executors = {
            name: InspectionExecutor(name, method, random.Random(0),  # type: ignore[arg-type]
                                     default_leader="sauv1", guard_s=GUARD_S,
                                     inspection_s=INSPECTION_S)
            for name in team[1:]}
        for client in self.clients.values():
            client.receive(self.own(lead))
        self.hear_all(0.0)

    @staticmethod
    def own(client: _Client) -> list[PropertyValue]:
        vehicle = client.service.vehicle
        return [pv for cls in ("Vehicle", "Target", "Task") for state in client.entities(cls)
                for prop in state.latest for pv in client.history(state.entity, prop)
                if pv.source == vehicle]

    def hear_all(self, at_s: float) -> None:
        for name, client in self.clients.items():
            for peer in self.team:
                if peer != name:
                    client.heard(peer, at_s)

    def plan(self, vehicle: str, t: float) -> PropertyValue:
        return self.leader.assert_values([NewValue(TASK, "assignee",
                                                   EntityRef(f"vehicle/{vehicle}"), t)])[0]

    def send(self, source: str, dest: str) -> None:
        """Everything ``source`` wrote reaches ``dest``."""
        origin = self.leader if source == "sauv1" else self.clients[source]
        self.clients[dest].receive(self.own(origin))

    def send_all(self, skip: tuple[tuple[str, str], ...] = ()) -> None:
        for source in self.team:
            for dest in self.team[1:]:
                if source != dest and (source, dest) not in skip:
                    self.send(source, dest)

    def decide(self, vehicle: str, t: float, x_m: float = 0.0) -> object:
        return self.executors[vehicle].decide(t, self.clients[vehicle], (x_m, 0.0, Z))

    def tick(self, vehicle: str, from_s: float, to_s: float, step_s: float = 5.0) -> None:
        """``vehicle`` decides every ``step_s`` from ``from_s`` up to before ``to_s``, each
        peer the test has not made silent heard at each step: its executor sees them
        heard through the silence of the others (witnesses, ``planner.witness``). The
        actions are not looked at."""
        client = self.clients[vehicle]
        t = from_s
        while t < to_s:
            client.hear_unsilenced(t)
            self.decide(vehicle, t)
            t += step_s
        client.hear_unsilenced(to_s)

    def classifications(self) -> list[PropertyValue]:
        return [pv for c in self.clients.values() for pv in c.history(TARGET, "classification")
                if pv.source == c.service.vehicle]


def test_a_vote_that_never_arrives_keeps_the_assignee_waiting_at_its_target():
    team = _Team()
    team.plan("iauv2", 1.0)
    team.send_all()
    for name in ("iauv1", "iauv3"):
        team.decide(name, 2.0)  # both vote for the plan
    team.send_all(skip=(("iauv1", "iauv2"),))  # iauv1's vote is lost on the way
    for t in (3.0, 4.0, 5.0):
        assert isinstance(team.decide("iauv2", t), Idle)
    assert team.executors["iauv2"].vote_waits == 3
    team.send("iauv1", "iauv2")
    assert isinstance(team.decide("iauv2", 6.0), Inspect)


def _silent_for(team: _Team, peer: str, since_s: float, silence_s: float) -> float:
    """iauv2 has not heard ``peer`` since ``since_s`` for ``silence_s``, and has heard the
    rest of the team throughout (they witness the silence: ``planner.witness``); returns
    now."""
    now = since_s + silence_s
    me = team.clients["iauv2"]
    me.silent(peer, since_s, since_s)
    team.tick("iauv2", since_s, now)
    me.silent(peer, since_s, now)
    return now


def test_a_given_up_peer_is_not_waited_for_unless_we_voted_the_task_to_it():
    team = _Team()
    first = team.plan("iauv3", 1.0)
    team.send_all()
    team.decide("iauv2", 2.0)  # iauv2 votes the task to iauv3 (a promise)
    team.decide("iauv1", 2.0)
    team.plan("iauv2", 3.0)  # iauv3 is lost: the leader gives the task to iauv2
    team.send_all(skip=(("iauv3", "iauv2"), ("iauv2", "iauv3")))
    team.decide("iauv1", 4.0)
    team.send("iauv1", "iauv2")
    # given up on (suspected beyond the guard), not yet released: iauv3 may be
    # inspecting the target on our old vote, out of our reach
    now = _silent_for(team, "iauv3", 3.0, SUSPECT_S + GUARD_S + 1.0)
    assert isinstance(team.decide("iauv2", now), Idle)
    # released (given up for one inspection longer): whatever it started is over
    now = _silent_for(team, "iauv3", 3.0, SUSPECT_S + GUARD_S + INSPECTION_S + 1.0)
    me = team.clients["iauv2"]
    me.heard("iauv1", now)
    me.heard("sauv1", now)
    assert isinstance(team.decide("iauv2", now), Inspect)
    vote = team.clients["iauv2"].latest(TASK, VOTE)
    assert vote is not None and vote.value != f"{first.source}#{first.seq}"


def test_a_given_up_peer_we_never_voted_the_task_to_does_not_delay_a_start():
    team = _Team()
    team.plan("iauv2", 1.0)
    team.send_all(skip=(("sauv1", "iauv3"),))  # iauv3 never hears of the plan
    team.decide("iauv1", 2.0)
    team.send("iauv1", "iauv2")
    now = _silent_for(team, "iauv3", 1.0, SUSPECT_S + GUARD_S + 1.0)
    assert isinstance(team.decide("iauv2", now), Inspect)


def _started(team: _Team) -> None:
    """The leader gives the task to iauv2, every vote reaches it, it starts at 3 s."""
    team.plan("iauv2", 1.0)
    team.send_all()
    for name in ("iauv1", "iauv3"):
        team.decide(name, 2.0)
    team.send_all()
    assert isinstance(team.decide("iauv2", 3.0), Inspect)


def _started_then_cut_off(team: _Team) -> float:
    """iauv2 starts the task with every vote, then hears nobody; returns the cut time."""
    _started(team)
    team.send_all()
    cut_s = 4.0  # the partition starts during the inspection
    team.executors["iauv2"].complete_inspection(3.0 + INSPECTION_S, team.clients["iauv2"],
                                                TARGET, "artefact")
    return cut_s


def test_a_result_obtained_cut_off_is_held_and_dropped_once_the_task_went_elsewhere():
    team = _Team()
    cut_s = _started_then_cut_off(team)
    me = team.clients["iauv2"]
    for peer in ("sauv1", "iauv1", "iauv3"):
        me.silent(peer, cut_s, 200.0)
    team.decide("iauv2", 200.0)
    assert me.history(TARGET, "classification") == []  # held, not in the outbox
    # meanwhile the others gave iauv2 up: the leader re-plans, iauv1 inspects
    team.plan("iauv1", 150.0)
    team.send_all(skip=(("iauv2", "iauv1"), ("iauv2", "iauv3"), ("iauv1", "iauv2"),
                        ("iauv3", "iauv2"), ("sauv1", "iauv2")))
    for name in ("iauv1", "iauv3"):  # the others hear the rest of the team throughout
        team.clients[name].silent("iauv2", cut_s, cut_s)
        team.tick(name, cut_s, 151.0)
    team.clients["iauv3"].silent("iauv2", cut_s, 151.0)  # given up on by the others
    team.decide("iauv3", 151.0)
    team.send("iauv3", "iauv1")
    team.tick("iauv1", 151.0, 151.0 + 90.0)
    team.clients["iauv1"].silent("iauv2", cut_s, 151.0 + 90.0)
    assert isinstance(team.decide("iauv1", 151.0 + 90.0), Inspect)
    # the partition heals: iauv2 hears everyone again, but not everything yet
    heal_s = 300.0
    for peer in ("sauv1", "iauv1", "iauv3"):
        me.heard(peer, heal_s)
    team.decide("iauv2", heal_s)
    assert me.history(TARGET, "classification") == []  # just back: not yet caught up
    team.send_all()
    for peer in ("sauv1", "iauv1", "iauv3"):
        me.heard(peer, heal_s + SUSPECT_S)
    team.decide("iauv2", heal_s + SUSPECT_S)
    assert me.history(TARGET, "classification") == []
    assert team.executors["iauv2"].results_dropped == 1


def test_a_result_obtained_cut_off_goes_out_once_back_and_nobody_took_the_task():
    team = _Team()
    cut_s = _started_then_cut_off(team)
    me = team.clients["iauv2"]
    heal_s = 120.0
    for peer in ("sauv1", "iauv1", "iauv3"):
        me.silent(peer, cut_s, heal_s - 1.0)
    team.decide("iauv2", heal_s - 1.0)
    for peer in ("sauv1", "iauv1", "iauv3"):
        me.heard(peer, heal_s)
    team.decide("iauv2", heal_s)
    assert me.history(TARGET, "classification") == []  # back, still catching up
    for peer in ("sauv1", "iauv1", "iauv3"):
        me.heard(peer, heal_s + SUSPECT_S)
    team.decide("iauv2", heal_s + SUSPECT_S)
    assert [pv.value for pv in me.history(TARGET, "classification")] == ["artefact"]


def _secured_then_cut_off_on_the_way(team: _Team) -> tuple[_Client, float]:
    """The task is iauv2's with every vote, but iauv2 is cut off before it reaches the
    target; it comes back (hears everyone) at the returned time, knowing nothing newer."""
    team.plan("iauv2", 1.0)
    team.send_all()
    for name in ("iauv1", "iauv3"):
        team.decide(name, 2.0)
    team.send_all()
    me = team.clients["iauv2"]
    assert isinstance(team.decide("iauv2", 2.5, x_m=50.0), GoTo)
    for peer in ("sauv1", "iauv1", "iauv3"):
        me.silent(peer, 3.0, 200.0)
    assert isinstance(team.decide("iauv2", 200.0, x_m=50.0), Idle)  # no leader: holds
    heal_s = 300.0
    for peer in ("sauv1", "iauv1", "iauv3"):
        me.heard(peer, heal_s)
    return me, heal_s


def test_a_vehicle_back_from_a_cut_does_not_start_on_the_votes_it_held_before_it():
    team = _Team()
    me, heal_s = _secured_then_cut_off_on_the_way(team)
    # meanwhile the others gave iauv2 up and the leader re-planned the task to iauv1
    team.plan("iauv1", 150.0)
    team.send_all(skip=(("sauv1", "iauv2"), ("iauv1", "iauv2"), ("iauv3", "iauv2")))
    # back at its target, holding every vote for its own old fact: it waits
    assert isinstance(team.decide("iauv2", heal_s), Idle)
    assert isinstance(team.decide("iauv2", heal_s + SUSPECT_S - 1.0), Idle)
    assert team.executors["iauv2"].catch_up_waits == 2
    team.send_all()  # the repair brings what happened meanwhile
    assert not isinstance(team.decide("iauv2", heal_s + SUSPECT_S + 1.0), Inspect)
    assert me.latest(TASK, "inProgressBy") is None  # iauv2 never started it
    plan = me.latest(TASK, "assignee")
    assert plan is not None and plan.value == EntityRef("vehicle/iauv1")


def test_the_catch_up_after_a_cut_is_bounded_by_the_suspicion_time():
    team = _Team()
    _, heal_s = _secured_then_cut_off_on_the_way(team)
    assert isinstance(team.decide("iauv2", heal_s + 1.0), Idle)
    # nobody took the task: once caught up it starts on the votes it holds
    assert isinstance(team.decide("iauv2", heal_s + SUSPECT_S + 1.0), Inspect)


def test_votes_written_since_contact_came_back_end_the_catch_up_for_their_task():
    team = _Team()
    _, heal_s = _secured_then_cut_off_on_the_way(team)
    assert isinstance(team.decide("iauv2", heal_s), Idle)  # catching up: old votes only
    # the leader plans the task to iauv2 again, knowing all that happened; the others
    # vote for that new fact after the heal
    team.plan("iauv2", heal_s + 1.0)
    team.send_all()
    for name in ("iauv1", "iauv3"):
        team.clients[name].heard("iauv2", heal_s + 2.0)
        team.decide(name, heal_s + 2.0)
    team.send_all()
    assert isinstance(team.decide("iauv2", heal_s + 3.0), Inspect)  # before SUSPECT_S
    assert team.executors["iauv2"].catch_up_waits == 1


def test_a_peer_not_yet_heard_after_a_cut_keeps_the_catch_up_going():
    team = _Team()
    me, heal_s = _secured_then_cut_off_on_the_way(team)
    me.silent("iauv1", 3.0, heal_s)  # iauv1 (it may have taken the task) not heard yet
    assert isinstance(team.decide("iauv2", heal_s), Idle)  # back in contact: catching up
    team.plan("iauv2", heal_s + 1.0)
    team.send_all(skip=(("iauv1", "iauv2"),))
    team.clients["iauv3"].heard("iauv2", heal_s + 2.0)
    team.decide("iauv3", heal_s + 2.0)
    team.send("iauv3", "iauv2")
    me.silent("iauv1", 3.0, heal_s + 3.0)
    # iauv1 is given up on, so the start rule leaves it out, but the fresh votes of the
    # others do not end the catch-up while it is not heard
    assert isinstance(team.decide("iauv2", heal_s + 3.0), Idle)
    assert team.executors["iauv2"].catch_up_waits == 2


def test_a_result_waits_for_the_leader_to_be_heard_after_the_inspection():
    team = _Team()
    _started(team)
    team.executors["iauv2"].complete_inspection(33.0, team.clients["iauv2"], TARGET, "natural")
    me = team.clients["iauv2"]
    me.heard("iauv1", 34.0)
    me.heard("iauv3", 34.0)  # the leader last heard before the inspection ended
    team.decide("iauv2", 34.0)
    assert me.history(TARGET, "classification") == []
    me.heard("sauv1", 35.0)
    team.decide("iauv2", 35.0)
    assert [pv.value for pv in me.history(TARGET, "classification")] == ["natural"]


def test_a_bidder_that_won_writes_its_result_after_withdrawing_its_bid():
    team = _Team("auction", TEAM[:3])  # the paper's team: one search, two inspection
    done_s = _auction_started(team) + INSPECTION_S
    team.executors["iauv2"].complete_inspection(done_s, team.clients["iauv2"], TARGET,
                                                "debris")
    team.decide("iauv2", done_s)  # the held target leaves the bundle: its bid is withdrawn
    assert team.clients["iauv2"].history(TASK, "bid")[-1].value == WITHDRAWN
    assert team.classifications() == []
    # cut off from everyone: iauv1 given up on (no voter is left to wait for), the
    # search vehicle not yet suspected; without a majority heard after the inspection
    # the result stays held
    late_s = done_s + SUSPECT_S - 5.0
    team.clients["iauv2"].silent("iauv1", late_s - SUSPECT_S - GUARD_S, late_s)
    team.clients["iauv2"].silent("sauv1", done_s - 1.0, late_s)
    team.decide("iauv2", late_s)
    assert team.classifications() == []
    team.hear_all(late_s + 1.0)
    for at_s in (late_s + 1.0, late_s + 1.0 + SUSPECT_S):  # back: heard for a suspicion time
        team.decide("iauv2", at_s)
    assert [pv.value for pv in team.classifications()] == ["debris"]


def _auction_started(team: _Team) -> float:
    """The nearer bidder, iauv2, wins and starts the task; returns the start time."""
    for t in range(1, 12):
        actions = {name: team.decide(name, float(t), x_m)
                   for name, x_m in (("iauv1", 30.0), ("iauv2", 0.0))}
        team.send_all()
        team.hear_all(float(t))
        if isinstance(actions["iauv2"], Inspect):
            return float(t)
    raise AssertionError("iauv2 never started")


def test_of_two_bidders_that_both_inspected_the_earlier_gives_its_result_up():
    team = _Team("auction", TEAM[:3])
    start_s = _auction_started(team)
    done_s = start_s + INSPECTION_S
    me = team.clients["iauv2"]
    team.executors["iauv2"].complete_inspection(done_s, me, TARGET, "debris")
    # iauv1, cut off from iauv2 meanwhile, gave it up and inspected the task too
    me.receive([PropertyValue(TASK, VOTE, "iauv1#900", done_s - 5.0, "iauv1", 899),
                PropertyValue(TASK, "inProgressBy", EntityRef("vehicle/iauv1"),
                              done_s - 5.0, "iauv1", 900)])
    team.hear_all(done_s + 1.0)
    team.decide("iauv2", done_s + 1.0)
    assert team.executors["iauv2"].results_dropped == 1 and team.classifications() == []
    vote = me.latest(TASK, VOTE)
    assert vote is not None and vote.source == "iauv2" and vote.value == "iauv1#900"


def test_a_bidder_cut_off_from_all_gives_nobody_up_on_a_shorter_threshold():
    # the attack of fault seed 44003: iauv2 wins the task in its own view (iauv1's bid
    # and vote never reached it), then hears nobody; it learnt a short threshold for
    # iauv1 and a long one for the search vehicle, so it suspects (and would give up)
    # iauv1 while still counting itself in contact through sauv1. iauv1, on the other
    # side, gave iauv2 up and took the task: iauv2 must not start it too.
    team = _Team("auction", TEAM[:3])
    me = team.clients["iauv2"]
    for t in (1.0, 2.0):
        team.decide("iauv2", t)
        team.send("iauv2", "iauv1")
    cut_s, long_s = 3.0, 10_000.0
    for t in range(3, 400, 5):
        me.silent("iauv1", cut_s, float(t))
        me.silent("sauv1", cut_s, float(t), threshold_s=long_s)
        assert not isinstance(team.decide("iauv2", float(t)), Inspect), t
    assert "iauv1" in {v.peer for v in me.liveness() if v.suspected}
    assert team.classifications() == []


def test_every_bid_written_is_the_value_the_other_bidders_store():
    wm = _Client("iauv1")
    for n, position in enumerate(((3.3333, 7.77777, Z), (12.345678, -1.0101, Z),
                                  (-8.1, 4.44449, Z)), start=1):
        add_target(wm, n, position)
    bidder = AuctionBidder("iauv1")
    open_targets = {f"target/{n}": pv.value for n in (1, 2, 3)
                    for pv in wm.history(f"target/{n}", "targetPosition")}
    bidder.update(1.0, wm, (0.123456, 0.987654, Z), open_targets,  # type: ignore[arg-type]
                  frozenset())
    bids = [pv for n in (1, 2, 3) for pv in wm.history(f"task/{n}", "bid")]
    assert bids
    term = PROPERTIES_BY_NAME["bid"]
    assert all(quantise_value(term, pv.value) == pv.value for pv in bids)


def _restart(team: _Team, vehicle: str) -> InspectionExecutor:
    """``vehicle``'s daemon is killed and restarted: a fresh executor, the world model kept."""
    fresh = InspectionExecutor(vehicle, "efficient", random.Random(1), default_leader="sauv1",
                               guard_s=GUARD_S, inspection_s=INSPECTION_S)
    team.executors[vehicle] = fresh
    return fresh


def test_a_vehicle_restarted_mid_inspection_or_holding_its_result_inspects_again():
    # a restart loses the executor's marks, locks and held result; the world model keeps
    # its old mark and votes. The fresh executor must agree with its own replicated past
    # (vote for the fact it started on) and finish the task, not wait for ever
    team = _Team()
    _started(team)
    team.send_all()
    fresh = _restart(team, "iauv2")  # killed mid-inspection
    assert isinstance(team.decide("iauv2", 10.0), Inspect)
    done_s = 10.0 + INSPECTION_S
    fresh.complete_inspection(done_s, team.clients["iauv2"], TARGET, "artefact")
    fresh = _restart(team, "iauv2")  # killed again, holding the result
    team.send_all()
    assert isinstance(team.decide("iauv2", done_s + 1.0), Inspect)
    assert fresh.vote_waits == 0 and team.classifications() == []
    fresh.complete_inspection(done_s + 1.0 + INSPECTION_S, team.clients["iauv2"], TARGET,
                              "artefact")
    team.hear_all(done_s + 2.0 + INSPECTION_S)
    team.decide("iauv2", done_s + 2.0 + INSPECTION_S)
    assert [pv.value for pv in team.classifications()] == ["artefact"]


def test_a_vehicle_that_leads_itself_holds_a_result_until_a_majority_is_heard_after_it():
    # iauv2 took the lead (term 1) and inspects as well: with no leader above it, a result
    # of its own waits, like a bidder's, for a majority of the team heard after the
    # inspection (cut off just after it, it would otherwise sit in its outbox while the
    # others take the task over)
    team = _Team()
    _started(team)
    me = team.clients["iauv2"]
    claim_leadership(me, 3.5, "iauv2", 1)
    team.executors["iauv2"].complete_inspection(33.0, me, TARGET, "artefact")
    for peer in ("sauv1", "iauv1", "iauv3"):
        me.silent(peer, 30.0, 36.0)  # nobody heard since 30 s, nobody suspected yet
    team.decide("iauv2", 36.0)
    assert me.history(TARGET, "classification") == []
    team.hear_all(37.0)
    team.decide("iauv2", 37.0)
    assert [pv.value for pv in me.history(TARGET, "classification")] == ["artefact"]
