# Rule: the daemons' pieces are checked in-process with in-memory world models and fakes;
# no server processes here. Clocks run fast (a high time scale) instead of sleeping.
"""Retrying world model, the stepping loop, the mission monitor, and bad daemon options."""

from __future__ import annotations

import io
import itertools
import json
import threading
import time

import pytest

from auvwm.cli import main
from auvwm.live.daemon_loop import DaemonStopping, RetryingWorldModel, run_stepper
from auvwm.live.monitor import MissionMonitor
from mission.scenario import generate_targets, load_scenario
from tests.helpers.flaky_world_model import FlakyWorldModel
from wm_client.api import RequestTimeout, ServerUnreachable
from wm_client.clock import ManualClock, MissionClock
from wm_client.interest import Interest
from wm_client.local import LocalClient
from wm_client.model import EntityRef, NewValue
from wm_server.json_log import EventLog
from wm_server.service import WorldModelService
from wm_server.store.memory import MemoryStore


def _log():
    out = io.StringIO()
    return EventLog("test", "v1", out), out




def test_retrying_world_model_rides_out_an_outage_and_redeclares_interests():
    log, out = _log()
    wm = FlakyWorldModel()
    connects: list[int] = []

    def connect():
        connects.append(1)
        return wm

    retrying = RetryingWorldModel(connect, "v1", threading.Event(), log, retry_s=0.001,
                                  max_retry_s=0.002, reconnect_after=2)
    interests = (Interest("Target"),)
    retrying.declare_interest(interests)
    wm.fail_next(3, ServerUnreachable("down"))  # the server goes away for three calls
    assert retrying.stats()["vehicle"] == "v1"
    assert wm.interests == [interests, interests]  # declared again once it answered
    assert retrying.outages == 1 and retrying.retries == 3
    assert len(connects) == 2  # reconnected after two failures in a row
    events = [json.loads(line)["event"] for line in out.getvalue().splitlines()]
    assert events == ["server_unavailable", "server_back"]


def test_retrying_world_model_retries_timeouts_and_stops_on_request():
    log, _ = _log()
    stop = threading.Event()
    wm = FlakyWorldModel(error=RequestTimeout("slow"))
    wm.down = True
    retrying = RetryingWorldModel(lambda: wm, "v1", stop, log, retry_s=0.001, max_retry_s=0.001)
    threading.Timer(0.05, stop.set).start()
    with pytest.raises(DaemonStopping):
        retrying.stats()
    assert retrying.retries > 1


def test_retrying_world_model_does_not_hide_rejections():
    from wm_client.api import RequestRejected

    log, _ = _log()
    wm = FlakyWorldModel()
    wm.fail_next(1, RequestRejected("bad value"))
    retrying = RetryingWorldModel(lambda: wm, "v1", threading.Event(), log)
    with pytest.raises(RequestRejected):
        retrying.stats()


def test_run_stepper_steps_at_requested_mission_times_then_idles():
    log, out = _log()
    clock = MissionClock(time.time(), time_scale=2000.0)  # 2000 mission s per wall s
    stop = threading.Event()
    seen: list[tuple[float, float]] = []

    def step(now_s, wm):
        wanted = seen[-1][1] if seen else 0.0
        next_s = now_s + 25.0 if len(seen) < 8 else float("inf")
        seen.append((now_s, next_s))
        assert now_s >= wanted
        return next_s

    thread = threading.Thread(target=lambda: run_stepper(step, FlakyWorldModel(),
                                                          clock, stop, log))
    thread.start()
    deadline = time.monotonic() + 10
    while "behaviour_finished" not in out.getvalue() and time.monotonic() < deadline:
        time.sleep(0.01)
    stop.set()
    thread.join(5)
    assert not thread.is_alive()
    assert len(seen) == 9
    assert all(b[0] >= a[1] for a, b in itertools.pairwise(seen))


def test_run_stepper_steps_early_when_woken():
    log, _ = _log()
    clock = MissionClock(time.time(), time_scale=1.0)
    stop = threading.Event()
    wake = threading.Event()
    seen: list[float] = []
    first_step = threading.Event()

    def step(now_s, wm):
        seen.append(now_s)
        first_step.set()
        if len(seen) == 2:
            stop.set()
        return now_s + 3600.0  # would sleep an hour of mission time unless woken

    thread = threading.Thread(target=lambda: run_stepper(
        step, FlakyWorldModel(), clock, stop, log, wake=wake))
    thread.start()
    assert first_step.wait(5)
    wake.set()
    thread.join(5)
    assert not thread.is_alive()
    assert len(seen) == 2 and seen[1] - seen[0] < 60.0
    assert not wake.is_set()


def test_run_stepper_reports_a_late_start():
    log, out = _log()
    clock = MissionClock(time.time() - 100.0, time_scale=1.0)  # mission began 100 s ago
    stop = threading.Event()

    def step(now_s, wm):
        stop.set()
        return now_s + 1.0

    assert run_stepper(step, FlakyWorldModel(), clock, stop, log) == 1
    late = [json.loads(x) for x in out.getvalue().splitlines()
            if json.loads(x)["event"] == "late_start"]
    assert late and late[0]["late_by_s"] >= 100.0


# ----------------------------------------------------------------------------- monitor


def _team(targets: int):
    scenario = load_scenario().with_overrides(targets=targets)
    truth = generate_targets(scenario, 5)
    clients = {
        # The clocks stay at 0 while the test writes later reports: no future check.
        v: LocalClient(WorldModelService(v, MemoryStore(), clock=ManualClock(),
                                         max_future_s=None))
        for v in ("sauv1", "iauv1", "iauv2")
    }
    return scenario, truth, clients


def _classify(client, target: str, by: str, t_s: float) -> None:
    client.assert_values([
        NewValue(target, "type", "Target", 0.0),
        NewValue(target, "targetPosition", (1.0, 2.0, 20.0), 0.0),
        NewValue(target, "classification", "artefact", t_s),
        NewValue(target, "classifiedBy", EntityRef(f"vehicle/{by}"), t_s),
    ])


def _monitor(scenario, truth, clients, timeout_s, connect=None, failures=None):
    log, _ = _log()
    islands = {v: f"tcp/127.0.0.1:{7000 + i}" for i, v in enumerate(clients)}
    return MissionMonitor(scenario, truth, islands, connect or clients.__getitem__,
                          MissionClock(time.time(), 1.0), threading.Event(), log,
                          timeout_s=timeout_s, poll_s=0.01, failures=failures)


def test_monitor_sees_completion_and_summarises():
    scenario, truth, clients = _team(2)
    for vehicle, client in clients.items():
        for k, target in enumerate(truth):
            by = "iauv1" if k == 0 else "iauv2"
            if vehicle in ("sauv1", by):
                _classify(client, target.entity, by, 100.0 + k)
            else:  # a peer's classification as it arrives over the link: the target whole
                client.assert_values([NewValue(target.entity, "type", "Target", 0.0),
                                      NewValue(target.entity, "targetPosition",
                                               target.position_m, 0.0),
                                      NewValue(target.entity, "classification", "natural", 1.0)])
    clients["iauv2"].assert_values([
        NewValue("vehicle/iauv2", "type", "InspectionAUV", 0.0),
        NewValue("vehicle/iauv2", "distanceTravelled_m", 42.5, 90.0)])
    clients["sauv1"].assert_values([
        NewValue("task/1", "type", "InspectionTask", 10.0),
        NewValue("task/1", "assignee", EntityRef("vehicle/iauv2"), 10.0),
        NewValue("task/1", "assignee", EntityRef("vehicle/iauv1"), 20.0)])
    summary = _monitor(scenario, truth, clients, timeout_s=1e9).run()
    assert summary["completed"] is True
    assert summary["classified_counts"] == {"sauv1": 2, "iauv1": 2, "iauv2": 2}
    assert summary["inspected_by_vehicle"] == {"iauv1": ["target/1"], "iauv2": ["target/2"]}
    assert summary["distance_per_vehicle_m"]["iauv2"] == 42.5
    assert summary["total_distance_m"] is None  # iauv1 never reported a distance
    assert summary["assignees"] == {"target/1": "iauv1"}
    assert summary["assignment_history"]["task/1"] == [(10.0, "iauv2"), (20.0, "iauv1")]


def test_a_search_vehicle_lost_before_a_poll_leaves_the_targets_survivors_know_counted():
    # Seen live (`team up --fail sauv1@900`): the loss came between two polls, the check
    # it triggers counted only the targets the survivors held at the last poll, all of
    # them classified, and the team was stopped with a target known but not inspected.
    scenario, truth, clients = _team(2)
    done, known = truth[0].entity, truth[1].entity
    for vehicle in ("iauv1", "iauv2"):
        _classify(clients[vehicle], done, "iauv1", 10.0)
    clients["iauv2"].assert_values([NewValue(known, "type", "Target", 0.0),
                                    NewValue(known, "targetPosition", (5.0, 5.0, 20.0), 0.0)])
    summary = _monitor(scenario, truth, clients, timeout_s=0.5,
                       failures={"sauv1": -1.0}).run()  # lost before the first poll
    assert summary["targets_counted"] == 2
    assert summary["completed"] is False, "complete with a known target uninspected"


def test_monitor_times_out_when_a_vehicle_lacks_a_classification():
    scenario, truth, clients = _team(2)
    for client in clients.values():
        _classify(client, truth[0].entity, "iauv1", 10.0)
    summary = _monitor(scenario, truth, clients, timeout_s=-1.0).run()
    assert summary["completed"] is False
    assert summary["classified_counts"] == {"sauv1": 1, "iauv1": 1, "iauv2": 1}


def test_monitor_keeps_watching_when_a_server_is_unreachable():
    scenario, truth, clients = _team(1)
    attempts = {"iauv2": 0}

    def connect(vehicle):
        if vehicle == "iauv2" and attempts["iauv2"] < 3:
            attempts["iauv2"] += 1
            raise ServerUnreachable("restarting")
        return clients[vehicle]

    for client in clients.values():
        _classify(client, truth[0].entity, "iauv1", 10.0)
    summary = _monitor(scenario, truth, clients, timeout_s=1e9, connect=connect).run()
    assert summary["completed"] is True
    assert attempts["iauv2"] == 3


def test_monitor_rejects_islands_that_are_not_the_team():
    scenario, truth, clients = _team(1)
    log, _ = _log()
    with pytest.raises(ValueError, match="do not match the scenario's team"):
        MissionMonitor(scenario, truth, {"sauv1": "tcp/127.0.0.1:1"}, clients.__getitem__,
                       MissionClock(), threading.Event(), log, timeout_s=1.0)


# ----------------------------------------------------------------------------- bad options

EP = "--connect=tcp/127.0.0.1:9"


@pytest.mark.parametrize(("argv", "message"), [
    (["vehicle", "--vehicle=zz", "--role=search", EP], "not in the scenario's team"),
    (["vehicle", "--vehicle=iauv1", "--role=search", EP], "has role 'inspection'"),
    (["vehicle", "--vehicle=sauv1", "--role=search", EP, "--scenario=/nonexistent.toml"],
     "cannot read scenario"),
    (["allocator", "--vehicle=zauv9", EP], "not in the scenario's team"),
    (["monitor", "--island=sauv1=tcp/127.0.0.1:9"], "do not match"),
    (["monitor", "--island=sauv1"], "VEHICLE=ENDPOINT"),
    (["monitor"], "give every vehicle"),
])
def test_daemons_refuse_bad_options_clearly(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    event = json.loads(err.strip().splitlines()[-1])
    assert event["event"] == "bad_options"
    assert message in event["error"]


@pytest.mark.parametrize(("argv", "message"), [
    (["vehicle", "--vehicle=sauv1", "--role=search", EP, "--time-scale=0"],
     "argument --time-scale: must be > 0"),
    (["vehicle", "--vehicle=sauv1", "--role=search", EP, "--targets=0"],
     "argument --targets: must be at least 1"),
    (["allocator", "--vehicle=sauv1", EP, "--replan-period-s=-1"],
     "argument --replan-period-s: must be > 0"),
    (["team", "up", "--time-scale=-2"], "argument --time-scale: must be > 0"),
    (["team", "up", "--targets=0"], "argument --targets: must be at least 1"),
    (["team", "up", "--time-limit-s=0"], "argument --time-limit-s: must be > 0"),
])
def test_out_of_range_values_are_refused_by_the_option_parser(capsys, argv, message):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(("argv", "message"), [
    (["team", "up", "--scenario=/nonexistent.toml"], "cannot read scenario file"),
    (["team", "up", "--scenario=nosuch"], "no packaged scenario 'nosuch'"),
    (["team", "up", "/nonexistent/compose.yml"], "cannot read"),
])
def test_team_up_refuses_bad_flags(capsys, tmp_path, argv, message):
    assert main([*argv, f"--run-dir={tmp_path}"]) == 2
    assert message in capsys.readouterr().err


def test_team_status_without_a_team(capsys, tmp_path):
    assert main(["team", "status", f"--run-dir={tmp_path}"]) == 2
    assert "no team state" in capsys.readouterr().err


# ----------------------------------------------------------------------------- resume


def test_a_restarted_vehicle_resumes_from_its_last_report():
    from auvwm.live.resume import resume_vehicle
    from mission.behaviours import build_vehicle

    scenario, truth, clients = _team(2)
    spec = next(s for s in scenario.vehicles() if s.vehicle == "iauv1")
    fresh = build_vehicle(scenario, spec, truth, method="efficient", seed=5)
    wm = clients["iauv1"]
    assert resume_vehicle(fresh, wm, spec.speed_mps, 300.0) is False  # nothing to resume
    assert fresh.position_m == spec.start_m
    wm.assert_values([
        NewValue("vehicle/iauv1", "type", "InspectionAUV", 0.0),
        NewValue("vehicle/iauv1", "position", (12.0, 34.0, 10.0), 290.0),
        NewValue("vehicle/iauv1", "distanceTravelled_m", 55.5, 290.0),
    ])
    again = build_vehicle(scenario, spec, truth, method="efficient", seed=5)
    assert resume_vehicle(again, wm, spec.speed_mps, 300.0) is True
    assert again.position_m == (12.0, 34.0, 10.0)
    assert again.distance_m == 55.5
    again.step(310.0, wm)  # and the behaviour carries on from there
    assert again.distance_m >= 55.5
