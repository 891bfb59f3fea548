# Rule: faults are injected into whole simulated missions through the same plan the CLI
# builds, and the checks read only the mission's summary and the vehicles' own stores.
"""Leader failover, reassignment and partitions in the simulated driver."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import pytest

from auvwm.cli import main
from mission.behaviours import InspectionVehicle
from mission.faults import FaultError, fault_plan, parse_failure, parse_partition
from mission.scenario import Scenario, load_scenario
from mission.sim_driver import MissionConfig, MissionRun, run_mission
from planner.leadership import current_leader, read_claims

# slow inspections: the survivors still have known work when a vehicle is lost
SCENARIO = load_scenario(Path(__file__).with_name("slow_inspection.toml"))


def _run(method: str, per: float, seed: int, fails: tuple[str, ...] = (),
         parts: tuple[str, ...] = (), targets: int = 6) -> MissionRun:
    config = MissionConfig(SCENARIO, seed=seed, method=method, targets=targets,
                           packet_error_rate=per, faults=fault_plan(fails, parts))
    mission = MissionRun(config.resolved(), seed, faults=config.faults)
    mission.run()
    return mission


@pytest.mark.parametrize("method", ["efficient", "greedy", "improved"])
def test_losing_the_leader_hands_over_to_a_standby_and_the_mission_completes(method: str):
    # seed 3: three targets are known and not all inspected when the leader is lost
    mission = _run(method, 0.0, 3, fails=("sauv1@400",), targets=5)
    s = mission.result().summary
    assert s["completed"], s
    assert [c["vehicle"] for c in s["leader_changes"]] == ["iauv1"]
    assert s["leader_changes"][0]["term"] == 1 and s["leader_changes"][0]["t"] > 400.0
    assert s["duplicate_inspections"] == 0
    assert s["failures"] == [{"vehicle": "sauv1", "t_s": 400.0}]
    # the search ended at 400 s: only targets a survivor knew count
    assert 0 < s["targets_counted"] < 5
    for vehicle in ("iauv1", "iauv2"):
        claims = read_claims(mission.team.client(vehicle))
        assert current_leader(claims, "sauv1").vehicle == "iauv1"


def test_a_lost_inspection_vehicles_tasks_are_reassigned():
    s = _run("greedy", 0.0, 5, fails=("iauv2@500",), targets=10).result().summary
    assert s["completed"] and s["reassigned_tasks"] >= 1
    assert s["targets_counted"] == 10
    assert s["leader_changes"] == [] and s["duplicate_inspections"] == 0


def test_a_partitioned_vehicle_claims_nothing_and_rejoins():
    mission = _run("efficient", 0.0, 3, parts=("iauv2@300-1100",))
    s = mission.result().summary
    assert s["completed"] and s["leader_changes"] == []  # cut off: no majority, no claim
    assert s["duplicate_inspections"] == 0
    assert s["classified_counts"]["iauv2"] == 6  # it caught up after the heal


@pytest.mark.parametrize(("method", "per", "seed", "partition"), [
    ("efficient", 0.0, 36000, "iauv2@632.9-1532.9"),
    ("auction", 0.0, 36008, "iauv2@548.3-1448.3"),
])
def test_a_result_left_in_the_outbox_of_a_cut_off_vehicle_is_not_repeated(
        method: str, per: float, seed: int, partition: str):
    # In these missions (the fault experiment's 15-minute partition) iauv2 had classified
    # a target and the result had not left it when the cut began; the others gave it up.
    # Without the takeover silence they inspect that target again: a duplicate.
    paper = load_scenario()

    def summary(scenario: Scenario) -> dict[str, Any]:
        config = MissionConfig(scenario, seed=seed, method=method, targets=10,
                               packet_error_rate=per, faults=fault_plan((), (partition,)))
        return run_mission(config).summary

    eager = summary(paper.with_overrides(takeover_after_s=0.0))
    assert eager["completed"] and eager["duplicate_inspections"] == 1
    s = summary(paper)
    assert paper.takeover_after_s > 15 * 60
    assert s["completed"] and s["duplicate_inspections"] == 0
    assert s["classified_counts"] == {"sauv1": 10, "iauv1": 10, "iauv2": 10}


@pytest.mark.parametrize("seed", [2, 3])
def test_a_plan_hidden_by_a_cut_off_leaders_later_value_is_written_again(seed: int):
    # sauv1 cut off: iauv1 takes term 1; iauv1 cut off: iauv2 takes term 2 while iauv1,
    # still leading in its own view, stamps later assignments. The link carries the
    # newest-stamped one, so iauv1 never got term 2's plan and kept voting for its own:
    # on seed 3 the assignee waited for that vote until the time limit (7 of 8
    # classified). Since relayers repeat values in flight to a peer deaf to their writer
    # (stop 19), seed 3 completes without a restated plan; on seed 2 the leader still
    # restates one (the mechanism stays exercised).
    config = MissionConfig(load_scenario(), seed=seed, targets=8, packet_error_rate=0.5,
                           faults=fault_plan((), ("sauv1@476.7-776", "iauv1@1154.1-1362.6")))
    mission = MissionRun(config.resolved(), seed, faults=config.faults)
    mission.run()
    s = mission.result().summary
    assert [c["term"] for c in s["leader_changes"]] == [1, 2]
    assert s["completed"], s["classified_counts"]
    assert s["duplicate_inspections"] == 0
    if seed == 2:
        assert sum(a.allocator.plans_restated for a in mission.allocators.values()) > 0


def test_no_fault_no_suspicion_no_change():
    s = _run("efficient", 0.8, 24).result().summary
    assert s["completed"] and s["suspicions"] == 0 and s["leader_changes"] == []
    assert s["failures"] == [] and s["partitions"] == []


def test_fault_specs_are_checked():
    assert parse_failure("sauv1@900").at_s == 900.0
    assert parse_partition("iauv2@500-1400").to_s == 1400.0
    for bad in ("sauv1", "sauv1@", "sauv1@-5", "@3", "sauv1@nan"):
        with pytest.raises(FaultError):
            parse_failure(bad)
    for bad in ("iauv2@5", "iauv2@9-3", "iauv2@a-b"):
        with pytest.raises(FaultError):
            parse_partition(bad)
    with pytest.raises(FaultError):
        fault_plan(["sauv1@1", "sauv1@2"]).check_team(["sauv1"])
    # healing one of two overlapping partitions would reopen links the other still cuts
    with pytest.raises(FaultError, match="overlap"):
        fault_plan(partitions=["iauv1@100-500", "iauv2@300-900"]).check_team(
            ["sauv1", "iauv1", "iauv2"])
    fault_plan(partitions=["iauv1@100-300", "iauv2@300-900"]).check_team(
        ["sauv1", "iauv1", "iauv2"])  # back to back is fine
    with pytest.raises(FaultError):
        run_mission(MissionConfig(SCENARIO, targets=2, faults=fault_plan(["zz9@1"])))


def test_cli_json_reports_faults(capsys: pytest.CaptureFixture[str]):
    code = main(["mission", "--targets", "4", "--seed", "25", "--json",
                 "--fail", "sauv1@2500", "--partition", "iauv2@100-200"])
    s = json.loads(capsys.readouterr().out)
    assert code == 0 and s["completed"]
    for key in ("failures", "leader_changes", "duplicate_inspections", "stale_inspections",
                "reassigned_tasks"):
        assert key in s
    assert s["partitions"] == [{"vehicle": "iauv2", "from_s": 100.0, "to_s": 200.0}]
    assert main(["mission", "--fail", "nobody@5"]) == 2


def test_vote_waits_are_reported_per_inspection_vehicle():
    # at rate 0.8 votes arrive late: vehicles wait at targets, and the summary says so
    mission = _run("efficient", 0.8, 7)
    s = mission.result().summary
    waits = {v: b.executor.vote_waits for v, b in mission.vehicles.items()
             if isinstance(b, InspectionVehicle)}
    assert s["vote_waits"] == waits and set(waits) == {"iauv1", "iauv2"}
    assert sum(waits.values()) > 0


def test_experiment_faults_writes_one_row_per_fault_and_a_report(tmp_path):
    out = tmp_path / "faults"
    code = main(["experiment", "faults", "--seeds", "1", "--methods", "greedy",
                 "--packet-error-rates", "0", "--targets1", "4", "--out", str(out),
                 "--no-progress", "--workers", "1"])
    assert code == 0
    with (out / "missions.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    # the fault-free mission and the four faults, on the fault seed base
    assert len(rows) == 5 and {r["seed"] for r in rows} == {"30000"}
    assert len({r["fault"] for r in rows}) == 5
    assert all(r["completed"] == "True" for r in rows)
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "## Completion rate" in report and "## Inspections" in report
    assert (out / "faults.png").stat().st_size > 0
