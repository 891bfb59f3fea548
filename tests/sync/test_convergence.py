# Rule: every interested replica converges under loss, duplication, reordering,
# corruption, partitions and restarts, and no replica stores what it did not ask for.
# Driven by the pure LossyTeam harness with seeded randomness; virtual time only.
"""Convergence tests of SyncCore teams over a lossy broadcast link."""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wm_client.interest import Interest
from wm_client.model import EntityRef
from wm_server.sync.sim import LossyTeam

KEY = b"team-key-for-convergence-tests!!"
TEAM = ("iauv1", "iauv2", "sauv1")
INTERESTS = {
    "sauv1": [Interest("Vehicle"), Interest("Target", ("classification", "classifiedBy"))],
    "iauv1": [Interest("Target"), Interest("Task"), Interest("Vehicle", ("position",))],
    "iauv2": [Interest("Task"), Interest("Target", ("targetPosition",))],
}


def make_team(per: float, seed: int, *, interests=INTERESTS, **kw) -> LossyTeam:
    team = LossyTeam(TEAM, KEY, per=per, rng=random.Random(seed), **kw)
    for vehicle, wanted in interests.items():
        team.set_interests(vehicle, wanted)
    return team


def mission(team: LossyTeam, rng: random.Random, *, targets: int = 6, rounds: int = 6) -> None:
    """A small mission: detections, tasks, re-assignments, positions, classifications."""
    for v, cls in (("sauv1", "SearchAUV"), ("iauv1", "InspectionAUV"), ("iauv2", "InspectionAUV")):
        team.write(v, f"vehicle/{v}", "type", cls)
    for r in range(rounds):
        for v in TEAM:
            team.write(v, f"vehicle/{v}", "position",
                       (rng.uniform(0, 100), rng.uniform(0, 100), rng.uniform(0, 30)))
        for i in range(r * targets // rounds + 1, (r + 1) * targets // rounds + 1):
            team.write("sauv1", f"target/{i}", "type", "Target")
            team.write("sauv1", f"target/{i}", "targetPosition",
                       (round(rng.uniform(0, 100), 2), round(rng.uniform(0, 100), 2), 20.0))
            team.write("sauv1", f"task/{i}", "type", "InspectionTask")
            team.write("sauv1", f"task/{i}", "target", EntityRef(f"target/{i}"))
            team.write("sauv1", f"task/{i}", "taskState", "assigned")
        for i in range(1, (r + 1) * targets // rounds + 1):
            team.write("sauv1", f"task/{i}", "assignee",
                       EntityRef(f"vehicle/iauv{1 + (i + r) % 2}"))
        if r >= 2:
            i = r - 1
            v = f"iauv{1 + i % 2}"
            team.write(v, f"target/{i}", "classification", "artefact")
            team.write(v, f"target/{i}", "classifiedBy", EntityRef(f"vehicle/{v}"))
            team.write(v, f"task/{i}", "taskState", "done")  # supersedes sauv1's value
        team.run_for(rng.uniform(5.0, 25.0))


def converge(team: LossyTeam, max_s: float) -> float:
    took = team.run_until(lambda: not team.problems(), max_s)
    assert took is not None, team.problems()[:5]
    return took


@pytest.mark.parametrize(("per", "max_s"), [(0.0, 200.0), (0.4, 1500.0), (0.8, 6000.0)])
def test_interested_replicas_converge_under_loss(per, max_s):
    for seed in range(6):
        team = make_team(per, seed)
        mission(team, random.Random(seed))
        converge(team, max_s)
        for r in team.replicas.values():
            assert r.core.stats()["dropped"] == {}


def test_liveness_at_95_percent_loss():
    team = make_team(0.95, 7)
    mission(team, random.Random(7))
    converge(team, 40_000.0)


def test_uninterested_replica_stores_nothing_and_nobody_sends_it_anything():
    interests = dict(INTERESTS, iauv2=[Interest("Mission")])
    team = make_team(0.2, 3, interests=interests)
    mission(team, random.Random(3))
    converge(team, 1500.0)
    iauv2 = team.replicas["iauv2"]
    assert {fact[0] for fact in iauv2.store} == {"iauv2"}
    assert iauv2.core.stats()["values_received"] == 0


def test_nothing_is_resent_after_acknowledgement():
    team = make_team(0.0, 1)
    mission(team, random.Random(1))
    converge(team, 200.0)
    team.run_for(60.0)  # let the last acknowledgements arrive
    before = {v: r.core.stats() for v, r in team.replicas.items()}
    team.run_for(600.0)
    for v, r in team.replicas.items():
        after = r.core.stats()
        assert after["values_sent"] == before[v]["values_sent"]
        assert after["values_resent"] == before[v]["values_resent"]
        assert after["packets_sent"] - before[v]["packets_sent"] <= 600 / 30 + 1  # heartbeats


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), per=st.sampled_from([0.0, 0.3, 0.6]),
       duplicate_p=st.floats(0.0, 0.5), jitter_s=st.floats(0.0, 12.0),
       corrupt_p=st.floats(0.0, 0.3))
def test_duplication_reordering_and_corruption_change_nothing(seed, per, duplicate_p, jitter_s,
                                                              corrupt_p):
    team = make_team(per, seed, duplicate_p=duplicate_p, jitter_s=jitter_s, corrupt_p=corrupt_p)
    mission(team, random.Random(seed), targets=4, rounds=4)
    converge(team, 4000.0)
    for r in team.replicas.values():
        assert set(r.core.stats()["dropped"]) <= {"bad_tag", "bad_version", "replay",
                                                 "truncated", "undecodable"}


def test_partitioned_vehicle_catches_up_after_the_partition_heals():
    team = make_team(0.3, 11)
    cut = {(a, b) for a in TEAM for b in TEAM if "iauv2" in (a, b) and a != b}
    team.blocked |= cut
    mission(team, random.Random(11))
    team.run_for(600.0)
    assert any("iauv2" in p for p in team.problems())
    assert all("iauv2" in p for p in team.problems())
    team.blocked -= cut
    converge(team, 2000.0)


@pytest.mark.parametrize("who", ["iauv1", "sauv1"])
def test_restarted_vehicle_catches_up_and_is_heard(who):
    team = make_team(0.3, 5)
    mission(team, random.Random(5), rounds=3)
    down = {(a, b) for a in TEAM for b in TEAM if who in (a, b) and a != b}
    team.blocked |= down  # the vehicle is down: it hears nothing and says nothing
    mission(team, random.Random(6), rounds=3)
    team.run_for(120.0)
    assert any(p.startswith(f"{who} ") for p in team.problems())
    team.restart(who)
    team.blocked -= down
    converge(team, 2500.0)
    restarted_at_s = team.now_s
    team.run_for(120.0)
    for v, r in team.replicas.items():
        if v != who:
            assert r.core.peers_heard()[who] > restarted_at_s
            assert "replay" not in r.core.stats()["dropped"]


def test_widened_interests_bring_the_values_written_before():
    team = make_team(0.3, 21)
    mission(team, random.Random(21))
    converge(team, 1500.0)
    def others_props() -> set[str]:
        return {v.prop for v in team.replicas["iauv2"].store.values()
                if v.source != "iauv2" and v.entity.startswith("target/")}

    assert others_props() == {"targetPosition"}
    widened = [*INTERESTS["iauv2"], Interest("Target", ("classification", "type"))]
    team.set_interests("iauv2", widened)
    assert team.problems()  # old values now wanted but not yet there
    converge(team, 1500.0)
    assert {"classification", "type"} <= others_props()


def test_bad_local_interests_are_refused():
    team = make_team(0.0, 1)
    with pytest.raises(ValueError, match="at most 32 Interest values"):
        team.replicas["sauv1"].core.set_local_interests(["Target"], 0.0)  # type: ignore[list-item]
