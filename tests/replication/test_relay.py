# Rule: relaying over the simulated channel, written as the situations it exists for: a
# chain A-B-C where A and C cannot hear each other, a writer that dies after one peer has
# its values, and the bound on what relaying costs (no loops, a bounded number of
# transmissions per value, silence once everyone holds everything). Seeds fixed.
"""Store-and-forward relaying in the sync core (issue 10, deliverables 2 and 5)."""

from __future__ import annotations

from collections import Counter
from functools import partial

import pytest

from channel_sim.team_sim import DeliveryEvent, SimTeam
from tests.replication.workload import schedule_workload, team_problems
from wm_client.interest import Interest
from wm_client.model import NewValue
from wm_server.link.settings import ChannelParams
from wm_server.sync.codec import decode_packet

ALL: tuple[Interest, ...] = (Interest(),)


def chain(relay: bool, per: float = 0.0, seed: int = 3) -> SimTeam:
    """sauv1 - iauv1 - iauv2 in a line: sauv1 and iauv2 cannot hear each other."""
    team = SimTeam(("sauv1", "iauv1", "iauv2"), params=ChannelParams(packet_error_rate=per),
                   seed=seed, relay=relay,
                   interests_by_vehicle={v: ALL for v in ("sauv1", "iauv1", "iauv2")})
    team.channel.block("sauv1", "iauv2")
    team.channel.block("iauv2", "sauv1")
    return team


@pytest.mark.parametrize("per", [0.0, 0.4])
def test_chain_converges_where_the_ends_cannot_hear_each_other(per: float) -> None:
    team = chain(relay=True, per=per)
    last_s = schedule_workload(team, "sauv1")
    team.run_until(last_s)
    assert team.run_until_true(lambda: not team_problems(team, {"iauv2": ALL}),
                               last_s + (600.0 if per == 0 else 3000.0))
    got = {pv.fact_id for pv in team.store("iauv2").iter_all() if pv.source == "sauv1"}
    assert got and all(s == "sauv1" for s, _ in got)  # original source kept
    assert team.service("iauv1").stats()["sync"]["values_relayed"] > 0


def test_without_relaying_the_far_end_never_hears_the_writer() -> None:
    team = chain(relay=False)
    last_s = schedule_workload(team, "sauv1")
    team.run_until(last_s + 600.0)
    assert not [pv for pv in team.store("iauv2").iter_all() if pv.source == "sauv1"]
    assert not team_problems(team, {"iauv1": ALL})  # the middle still hears the writer


def test_a_dead_writers_values_still_reach_a_peer_that_missed_them() -> None:
    team = SimTeam(("sauv1", "iauv1", "iauv2"), params=ChannelParams(packet_error_rate=0.3),
                   seed=8, interests_by_vehicle={v: ALL for v in ("sauv1", "iauv1", "iauv2")})
    team.partition("iauv2")  # iauv2 away while sauv1 writes
    last_s = schedule_workload(team, "sauv1")
    team.run_until(last_s)
    assert team.run_until_true(lambda: not team_problems(team, {"iauv1": ALL}), last_s + 2000.0)
    team.mute("sauv1")  # the writer dies: from now on only iauv1 holds its values
    team.heal()
    assert team_problems(team, {"iauv2": ALL})
    assert team.run_until_true(lambda: not team_problems(team, {"iauv2": ALL}),
                               team.now_s + 3000.0)


def test_a_dead_writers_value_in_flight_to_a_deaf_peer_rides_every_packet_with_room():
    # The attack of fault seed 59846 (auction, PER 0.8): an inspection vehicle's result
    # reached only one peer before it died. That peer, the only path left, sent it one
    # copy per report round (sent, wait for the other's report, send again), 1,140 s at
    # PER 0.8, while the other gave the dead one up and inspected the target again. A
    # relayed value in flight to a peer that does not hear its writer now goes again in
    # every packet that has room, like our own values.
    team = SimTeam(("sauv1", "iauv1", "iauv2"), params=ChannelParams(packet_error_rate=0.8),
                   seed=4, interests_by_vehicle={v: ALL for v in ("sauv1", "iauv1", "iauv2")})
    team.channel.block("sauv1", "iauv2")  # iauv2 never hears the writer
    team.run_until(600.0)  # the peers have long heard each other (at this loss rate)
    team.client("sauv1").assert_values([NewValue("target/1", "type", "Target", 1.0),
                                        NewValue("target/1", "classification", "debris", 1.0)])
    fact = next(pv.fact_id for pv in team.store("sauv1").iter_all()
                if pv.prop == "classification")
    assert team.run_until_true(lambda: team.store("iauv1").contains(*fact), 1200.0)
    team.mute("sauv1")
    start = team.service("iauv1").stats()["sync"]
    assert team.run_until_true(lambda: team.store("iauv2").contains(*fact),
                               team.now_s + 3000.0)
    end = team.service("iauv1").stats()["sync"]
    packets = end["packets_sent"] - start["packets_sent"]
    copies = (end["values_relayed"] + end["values_resent"]
              - start["values_relayed"] - start["values_resent"])
    assert packets >= 3  # the value was lost on the way a few times: a real test of it
    assert copies >= packets - 1


def test_relaying_is_bounded_and_falls_silent_once_everyone_holds_everything() -> None:
    team_ids = ("sauv1", "iauv1", "iauv2", "iauv3", "iauv4")
    team = SimTeam(team_ids, params=ChannelParams(packet_error_rate=0.4), seed=5,
                   interests_by_vehicle={v: ALL for v in team_ids})
    sends: Counter[tuple[str, int]] = Counter()
    seen: set[tuple[str, int]] = set()

    def count(event: DeliveryEvent) -> None:
        packet = decode_packet(event.data, b"auvwm-simulated-team-key-000000", sorted(team_ids))
        if (packet.source, packet.packet_seq) in seen:
            return  # one transmission, heard by several receivers
        seen.add((packet.source, packet.packet_seq))
        for item in packet.values:
            sends[item.value.fact_id] += 1

    team.on_delivery(count)
    last_s = schedule_workload(team, "sauv1")
    def introduce(vehicle: str) -> None:
        team.client(vehicle).assert_values(
            [NewValue(f"vehicle/{vehicle}", "type", "InspectionAUV", team.now_s)])

    for k, v in enumerate(team_ids[1:]):
        team.call_at(7.0 + k, partial(introduce, v))
    team.run_until(last_s)
    interests = {v: ALL for v in team_ids}
    assert team.run_until_true(lambda: not team_problems(team, interests), last_s + 3000.0)
    reliable = {f: n for f, n in sends.items() if f in {
        pv.fact_id for pv in team.store("sauv1").iter_all() if pv.prop != "position"}}
    # every value crossed the link; none was sent more than a few times per receiver
    assert reliable and max(reliable.values()) <= 4 * (len(team_ids) - 1)
    assert sum(reliable.values()) / len(reliable) <= 2 * (len(team_ids) - 1)
    team.run_until(team.now_s + 120.0)  # the last acknowledgements
    before = {v: team.service(v).stats()["sync"] for v in team_ids}
    team.run_until(team.now_s + 1200.0)
    for v in team_ids:
        after = team.service(v).stats()["sync"]
        for counter in ("values_sent", "values_relayed", "values_resent"):
            assert after[counter] == before[v][counter], (v, counter)
