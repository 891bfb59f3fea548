# Rule: a server that crashes and restarts over its kept store resumes: its new packets
# are not dropped as replays, it catches up on what it missed, and nothing is duplicated.
"""Restarts of a vehicle's server in the simulated team."""

from __future__ import annotations

from channel_sim.team_sim import SimTeam
from tests.replication.workload import TEAM, converged, schedule_workload
from wm_client.interest import Interest
from wm_client.model import NewValue
from wm_server.link.settings import ChannelParams
from wm_server.store.memory import MemoryStore

ALL = (Interest(),)


def make(per: float = 0.3, seed: int = 4) -> SimTeam:
    return SimTeam(TEAM, params=ChannelParams(packet_error_rate=per), seed=seed,
                   interests_by_vehicle={v: ALL for v in TEAM})


def test_restarted_writer_keeps_numbering_and_its_new_values_arrive() -> None:
    team = make()
    last_s = schedule_workload(team, "sauv1", n_targets=3, n_positions=4)
    team.run_until(last_s)
    assert team.run_until_true(lambda: converged(team, "sauv1", "iauv1", ALL), last_s + 2000.0)
    seq_before = team.store("sauv1").max_seq("sauv1")
    team.restart("sauv1")
    [pv] = team.client("sauv1").assert_values(
        [NewValue("target/1", "classification", "debris", team.now_s)])
    assert pv.seq == seq_before + 1
    for v in ("iauv1", "iauv2"):
        store = team.store(v)

        def arrived(store: MemoryStore = store) -> bool:
            return store.contains("sauv1", pv.seq)

        assert team.run_until_true(arrived, team.now_s + 2000.0), (
            f"{v} never got the post-restart value")
    assert team.restarts["sauv1"] == 1


def test_restarted_reader_catches_up_on_what_it_missed() -> None:
    team = make()
    last_s = schedule_workload(team, "sauv1", n_targets=3, n_positions=6)
    assert team.run_until_true(lambda: team.store("iauv2").count() > 0, 60.0)
    team.partition("iauv2")
    team.run_until(last_s + 50.0)
    count_before = team.store("iauv2").count()
    assert count_before > 0
    assert not converged(team, "sauv1", "iauv2", ALL)
    team.restart("iauv2")
    assert team.store("iauv2").count() == count_before  # the store survived
    team.heal()
    assert team.run_until_true(lambda: converged(team, "sauv1", "iauv2", ALL),
                               team.now_s + 3000.0)
    ids = [pv.fact_id for pv in team.store("iauv2").iter_all()]
    assert len(ids) == len(set(ids))


def test_restarted_server_asks_again_for_what_its_clients_declared() -> None:
    # the clients declared (not the team's construction), and none declares again after
    # the crash: peers send a server only what it asks for, so a restart that forgot the
    # interests left the vehicle deaf (a live mission stalled on votes that never came)
    team = SimTeam(TEAM, params=ChannelParams(packet_error_rate=0.3), seed=5)
    for v in TEAM:
        team.client(v).declare_interest(ALL)
    sauv1 = team.client("sauv1")
    sauv1.assert_values([NewValue("target/1", "type", "Target", 1.0)])
    assert team.run_until_true(lambda: team.store("iauv1").count() > 0, 600.0)
    team.restart("iauv1")
    assert team.service("iauv1").interests == ALL
    [pv] = sauv1.assert_values([NewValue("target/1", "classification", "debris", team.now_s)])
    assert team.run_until_true(lambda: team.store("iauv1").contains("sauv1", pv.seq),
                               team.now_s + 2000.0), "the restarted server was sent nothing"
