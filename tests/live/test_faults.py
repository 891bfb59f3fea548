# Rule: faults are injected the way they happen in the field (a process killed, a link
# process frozen) into a real local team, and the test checks the team recovers by itself
# and the mission completes. Waits are conditions with deadlines.
"""End-to-end fault tests: kill -9 of a server (and of a vehicle), SIGSTOP of the proxy."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

from tests.live.team_run import TeamRun

pytestmark = [pytest.mark.live, pytest.mark.slow, pytest.mark.timeout(150)]


def _facts(client, entity: str, prop: str) -> set[tuple[str, int]]:
    return {pv.fact_id for pv in client.history(entity, prop)}


def test_killed_inspection_server_restarts_with_its_store_and_the_mission_completes(
        tmp_path: Path):
    team = TeamRun(tmp_path, packet_error_rate=0.2, time_scale=60, targets=5, seed=3,
                   lead_s=8).start()
    try:
        # mid-mission: targets detected, tasks assigned, iauv1 under way
        team.wait_mission_time(330.0, timeout_s=60)
        with team.client("iauv1") as client:
            # targets are found where the search track passes them: whichever is first.
            # A task's values travel in separate packets: wait for its assignee, its
            # target and that target's position to have all arrived
            def assigned_target() -> str | None:
                for k in range(1, 6):
                    target = client.latest(f"task/{k}", "target")
                    if client.latest(f"task/{k}", "assignee") is not None \
                            and target is not None \
                            and client.latest(target.value.id, "targetPosition") is not None:
                        return str(target.value.id)
                return None

            target_id = team.wait_for(assigned_target, 30,
                                      "iauv1's server to hold a task assignment and its target")
            own = _facts(client, "vehicle/iauv1", "position")
            received = _facts(client, target_id, "targetPosition")
            before = client.stats()["values_stored"]
        assert own and received
        status = team.status()
        assert status["launcher_running"] is True
        for vehicle in ("sauv1", "iauv1", "iauv2"):
            report = status["servers"][vehicle]
            assert report["reachable"] is True and report["values_stored"] > 0
            assert report["peers_heard"], f"{vehicle} heard nobody"
        assert "server-iauv1" in team.status_text()
        pid = team.wait_for(lambda: team.service("server-iauv1")["pid"], 10,
                            "the launcher to list server-iauv1's pid")
        os.kill(pid, signal.SIGKILL)
        restarted = team.wait_for(
            lambda: (svc := team.service("server-iauv1"))["restarts"] >= 1
            and svc["pid"] not in (None, pid) and svc["health"] == "healthy" and svc,
            60, "the launcher to restart server-iauv1 and find it healthy")
        assert restarted["restarts"] == 1
        with team.client("iauv1") as client:
            # nothing acknowledged before the kill is lost
            assert own <= _facts(client, "vehicle/iauv1", "position")
            assert received <= _facts(client, target_id, "targetPosition")
            assert client.stats()["values_stored"] >= before
            # it hears its peers again over the link
            team.wait_for(lambda: {"sauv1", "iauv2"} <= set(client.stats()["peers_heard"]),
                          60, "the restarted server to hear both peers")
        # a vehicle daemon killed too is restarted (on-failure) and resumes where it was
        vehicle_pid = team.service("vehicle-iauv2")["pid"]
        os.kill(vehicle_pid, signal.SIGKILL)
        team.wait_for(lambda: '"vehicle": "iauv2", "event": "resumed"' in team.log_text(), 60,
                      "vehicle-iauv2 to restart and resume from its last report")
        code = team.wait_exit(timeout_s=100)
        assert code == 0, team.tail()
        result = team.result()
        assert result["completed"] is True
        assert result["classified_counts"] == {"sauv1": 5, "iauv1": 5, "iauv2": 5}
        log = team.log_text()
        assert '"event": "service_exited", "service": "server-iauv1", "code": -9' in log
        assert '"event": "server_unavailable"' in log  # the vehicle rode out the outage
        assert '"event": "server_back"' in log
    finally:
        team.close()


def test_frozen_proxy_for_30_mission_seconds_the_team_recovers(tmp_path: Path):
    team = TeamRun(tmp_path, packet_error_rate=0.2, time_scale=30, targets=5, seed=4,
                   lead_s=8).start()
    try:
        team.wait_mission_time(240.0, timeout_s=60)
        proxy_pid = team.service("proxy")["pid"]
        with team.client("sauv1") as leader:
            team.wait_for(lambda: "iauv1" in leader.stats()["peers_heard"], 30,
                          "the leader to hear iauv1 before the fault")
            os.kill(proxy_pid, signal.SIGSTOP)
            try:
                stopped_at_s = team.mission_time_s()
                team.wait_mission_time(stopped_at_s + 30.0, timeout_s=10)
                stats = leader.stats()
                silent_s = stats["now_s"] - stats["peers_heard"]["iauv1"]
                assert silent_s >= 25.0, f"the link was not cut: heard iauv1 {silent_s} s ago"
            finally:
                os.kill(proxy_pid, signal.SIGCONT)
            resumed_at_s = team.mission_time_s()

            def heard_again() -> bool:
                stats = leader.stats()
                return float(stats["peers_heard"].get("iauv1", -1.0)) > resumed_at_s

            team.wait_for(heard_again, 30, "the leader to hear iauv1 after SIGCONT")
        code = team.wait_exit(timeout_s=120)
        assert code == 0, team.tail()
        result = team.result()
        assert result["completed"] is True
        assert result["classified_counts"] == {"sauv1": 5, "iauv1": 5, "iauv2": 5}
        assert team.service("proxy")["restarts"] == 0  # it recovered, it was not restarted
    finally:
        team.close()
