"""The experiment plan, runner, CSV, verdicts, figures and report, on a fake mission runner."""

from __future__ import annotations

import ctypes
import math
import signal
from pathlib import Path
from typing import Any

import pytest

from mission.bootstrap import Interval, combine, mean_interval, paired_interval, verdict
from mission.claims import judge_all
from mission.experiment import (
    CSV_FIELDS,
    ExperimentPlan,
    PlanError,
    PlannedMission,
    aggregate,
    plan_missions,
    read_csv,
    run_experiment,
    run_missions,
    stat,
    write_csv,
)
from mission.report import render_report
from mission.report_figures import write_figures
from mission.scenario import Scenario, load_scenario
from tests.helpers.waiting import wait_for


def fake_runner(scenario: Scenario, p: PlannedMission) -> dict[str, Any]:
    """A stand-in mission: numbers made from the plan so every statistic is predictable.

    Efficient is 30 s slower and travels 40 m less than greedy (spread 5 vs 9 m per set);
    time grows as the cube of the rate; the paper-like link never completes above rate 0.
    """
    jitter = (p.seed * 7919 % 13) - 6.0  # the same for every method of a set
    rate = p.packet_error_rate
    time_s = 600.0 + 1000.0 * rate ** 3 + 10.0 * jitter + (30.0 if p.method == "efficient"
                                                           else 0.0)
    distance_m = 300.0 + (0.0 if p.method == "efficient" else 40.0) + jitter * (
        5.0 if p.method == "efficient" else 9.0)
    if p.method == "improved":  # 20 % shorter than efficient, 40 s faster
        distance_m, time_s = 0.8 * (300.0 + 5.0 * jitter), time_s - 40.0
    completed = p.link_mode == "reliable" or rate == 0.0
    return {"seed_set": p.seed_set, "experiment": p.experiment, "method": p.method,
            "link_mode": p.link_mode, "targets": p.targets, "per": rate, "set": p.set_index,
            "seed": p.seed, "completed": completed,
            "completion_time_s": time_s if completed else None, "total_distance_m": distance_m,
            "search_distance_m": 100.0, "optimum_distance_m": 250.0,
            "optimum_ratio": distance_m / 250.0, "first_detection_s": 10.0,
            "last_detection_s": 500.0, "packets_sent": 10, "packets_delivered": 18,
            "packets_lost": 2, "bytes_sent": 5000, "inspections_spread": p.set_index % 2,
            "plans": 12, "plans_annealed": 3 if p.experiment == 3 else 0, "largest_plan": 11,
            "annealed_checked": 3 if p.experiment == 3 else 0,
            "annealed_gap_mean": 0.01 if p.experiment == 3 else None,
            "annealed_gap_max": 0.02 if p.experiment == 3 else None}


TINY = ExperimentPlan(methods=("efficient", "greedy", "improved"), seed_sets=(5000, 7000),
                      sets1=6, targets1=3, packet_error_rates=(0.0, 0.4, 0.8), sets2=6, targets2=20,
                      sets3=2)


def test_the_default_plan_covers_three_seed_sets_and_both_link_modes():
    missions = plan_missions(ExperimentPlan())
    per_set = 3 + 10 * 4 + 5 * 10 * (4 + 2)  # TSP exercise, experiment 2, experiment 1
    assert len(missions) == 3 * per_set
    assert {m.seed_set for m in missions} == {4000, 6000, 8000}
    exp1 = [m for m in missions if m.experiment == 1 and m.seed_set == 4000]
    seeds = {(m.set_index, m.packet_error_rate, m.method, m.link_mode): m.seed for m in exp1}
    assert all(seed == 4000 + key[0] for key, seed in seeds.items())
    assert {m.method for m in exp1 if m.link_mode == "paper-like"} == {"efficient", "greedy"}
    all_seeds = [(m.experiment, m.seed) for m in missions]
    by_seed = {seed for _, seed in all_seeds}
    assert len(by_seed) == len({(e, s) for e, s in all_seeds})  # experiments never share seeds


@pytest.mark.parametrize(("plan", "message"), [
    (ExperimentPlan(seed_sets=(4000, 4500)), "overlap"),
    (ExperimentPlan(seed_sets=(89500,)), "calibrated on"),
    (ExperimentPlan(seed_sets=(90999,)), "calibrated on"),
    (ExperimentPlan(sets1=301), "sets1 must be between"),
    (ExperimentPlan(seed_sets=()), "at least one seed set"),
])
def test_plans_touching_calibration_seeds_or_overlapping_are_refused(plan, message):
    with pytest.raises(PlanError, match=message):
        run_experiment(load_scenario(), plan, workers=1, runner=fake_runner)


@pytest.mark.parametrize("workers", [1, 2])
def test_runner_writes_csv_figures_and_report(tmp_path: Path, workers: int):
    seen: list[tuple[int, int]] = []
    rows = run_experiment(load_scenario(), TINY, workers=workers, runner=fake_runner,
                          progress=lambda done, total: seen.append((done, total)))
    assert len(rows) == len(plan_missions(TINY)) == seen[-1][0] == seen[-1][1]
    assert rows == [fake_runner(load_scenario(), p) for p in plan_missions(TINY)]
    csv_path = write_csv(tmp_path / "missions.csv", rows)
    assert csv_path.read_text().splitlines()[0] == ",".join(CSV_FIELDS)
    assert read_csv(csv_path) == rows
    for fig in write_figures(tmp_path, rows):
        assert fig.exists() and fig.read_bytes()[:4] == b"\x89PNG"
    report = render_report(rows, load_scenario(), wall_s=1.0, command="auvwm experiment paper",
                           workers=workers)
    assert "Table I: mission completion time, 20 targets, rate 0" in report
    assert "35.54 ± 1.13" in report and "457.75 ± 70.52" in report
    assert "| seeds 5000 | seeds 7000 | all sets |" in report
    assert "Experiment 1: 3 targets at each packet error rate" in report
    assert "The TSP exercise (2 sets per seed set)" in report and "| 12 (25%)" not in report


def gated_runner(scenario: Scenario, job: tuple[str, int]) -> dict[str, Any]:
    """Mission ``index`` of a run in folder ``where``: leaves a marker (saying whether
    Ctrl-C is ignored in this worker and which signal its parent's death sends it); every
    mission but the first waits for ``go``."""
    where, index = Path(job[0]), job[1]
    ignored = signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    death_signal = ctypes.c_int(0)
    ctypes.CDLL(None).prctl(2, ctypes.byref(death_signal))  # PR_GET_PDEATHSIG
    (where / f"ran-{index}").write_text(("ignored" if ignored else "handled")
                                        + f" {death_signal.value}")
    if index > 0:
        wait_for(lambda: (where / "go").exists(), 30.0, "the test to release the missions")
    return {"index": index}


@pytest.mark.slow
def test_ctrl_c_during_a_parallel_run_stops_it_instead_of_running_every_queued_mission(
        tmp_path: Path):
    # The user presses Ctrl-C after the first mission of forty: the terminal sends SIGINT
    # to the whole process group, the parent sees KeyboardInterrupt.
    def interrupt(done: int, total: int) -> None:
        (tmp_path / "go").touch()
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_missions(load_scenario(), [(str(tmp_path), i) for i in range(40)], gated_runner,
                     workers=2, progress=interrupt)
    ran = sorted(tmp_path.glob("ran-*"))
    assert len(ran) <= 10, f"{len(ran)} of 40 missions ran after Ctrl-C"
    assert {path.read_text() for path in ran} == {f"ignored {int(signal.SIGKILL)}"}, \
        "workers must leave Ctrl-C to the parent, not die mid-mission, and die with it"


def test_verdicts_follow_the_rows():
    rows = [fake_runner(load_scenario(), p) for p in plan_missions(TINY)]
    claims = {c.key: c.verdict for c in judge_all(rows, "test")}
    assert claims["table2_less_distance"] == "holds"
    assert claims["table2_smaller_spread"] == "holds"
    assert claims["table1_same_time"] == "holds"  # 30 s of ~10 min
    assert claims["fig4_rises:reliable:efficient"] == "holds"
    assert claims["fig4_quadratic:reliable:greedy"] == "holds"  # a cube is more than quadratic
    assert claims["fig5_less_distance:reliable"] == "holds"
    assert claims["success_top_rate:reliable"] == "holds"
    assert claims["success_top_rate:paper-like"] == "fails"
    assert claims["fig4_rises:paper-like:efficient"] == "n/a"  # nothing completed above 0
    assert claims["ours_improved"] == "holds"
    # make greedy shorter than efficient: the distance claims must now fail
    flipped = [{**r, "total_distance_m": 1000.0 - r["total_distance_m"]} for r in rows]
    claims = {c.key: c.verdict for c in judge_all(flipped, "test")}
    assert claims["table2_less_distance"] == "fails"
    assert claims["fig5_less_distance:reliable"] == "fails"
    # an incomplete mission at the top rate breaks the success claim
    broken = [dict(r) for r in rows]
    next(r for r in broken if r["per"] == 0.8 and r["link_mode"] == "reliable")[
        "completed"] = False
    claims = {c.key: c.verdict for c in judge_all(broken, "test")}
    assert claims["success_top_rate:reliable"] == "fails"


def test_a_difference_lost_in_the_noise_is_inconclusive():
    rows = [fake_runner(load_scenario(), p) for p in plan_missions(TINY)]
    noisy = []
    for r in rows:  # efficient 2 m shorter on average, with a ±40 m set-to-set swing
        swing = 40.0 * (1 if (r["set"] + (r["method"] == "greedy")) % 2 else -1)
        bias = -2.0 if r["method"] == "efficient" else 0.0
        noisy.append({**r, "total_distance_m": 300.0 + swing + bias})
    claims = {c.key: c.verdict for c in judge_all(noisy, "test")}
    assert claims["table2_less_distance"] == "inconclusive"


def test_labels_follow_the_configuration_run():
    small = ExperimentPlan(methods=("efficient", "greedy"), seed_sets=(5000,), sets1=3,
                           targets1=2, packet_error_rates=(0.0, 0.8), sets2=3, targets2=4, sets3=0)
    rows = run_experiment(load_scenario(), small, workers=1, runner=fake_runner)
    report = render_report(rows, load_scenario(), wall_s=None, command="x", workers=1)
    assert "Table I: mission completion time, 4 targets, rate 0" in report
    assert "20 targets" not in report.split("## Verdicts")[1].split("The paper's Tables")[0]
    assert "35.54" not in report and "not set beside" in report
    assert "Experiment 1: 2 targets at each packet error rate" in report
    assert "TSP exercise" not in report


def test_bootstrap_intervals_are_deterministic_and_verdicts_follow_the_interval():
    values = [1.0, 2.0, 3.0, 4.0, 5.0, None]
    a = mean_interval(values, label="x")
    assert a == mean_interval(values, label="x") and a.n == 5
    assert a.low < a.estimate == 3.0 < a.high
    diff = paired_interval({"a": [1.0, 2.0, 3.0], "b": [2.0, 3.0, 4.5]},
                           lambda c: c["a"].mean(axis=1) - c["b"].mean(axis=1), label="d")
    assert diff.high < 0 and verdict(diff, below=0.0) == "holds"
    assert verdict(Interval(1.0, 0.5, 2.0, 5), below=0.0) == "fails"
    assert verdict(Interval(0.1, -0.5, 0.6, 5), below=0.0) == "inconclusive"
    assert verdict(Interval(0.05, -0.02, 0.08, 5), within=(-0.1, 0.1)) == "holds"
    assert verdict(Interval(0.2, 0.15, 0.3, 5), within=(-0.1, 0.1)) == "fails"
    assert verdict(Interval(math.nan, math.nan, math.nan, 1), above=0.0) == "n/a"
    assert combine(["holds", "holds"]) == "holds"
    assert combine(["holds", "fails", "inconclusive"]) == "fails"
    assert combine(["holds", "n/a"]) == "inconclusive"
    with pytest.raises(ValueError, match="aligned"):
        paired_interval({"a": [1.0], "b": [1.0, 2.0]}, lambda c: c["a"][:, 0], label="bad")


def test_statistics_group_by_seed_set_and_link_mode():
    rows = [fake_runner(load_scenario(), p) for p in plan_missions(TINY)]
    groups = aggregate(rows)
    keys = {(g.seed_set, g.experiment, g.method, g.link_mode, g.per) for g in groups}
    assert (5000, 1, "greedy", "paper-like", 0.8) in keys
    paper_like = next(g for g in groups if g.link_mode == "paper-like" and g.per == 0.8)
    assert paper_like.completed == 0 and paper_like.missions == 6


def test_stat_uses_sample_std():
    s = stat([1.0, 2.0, 3.0])
    assert (s.mean, s.std, s.n) == (2.0, 1.0, 3)
    assert stat([5.0]).std == 0.0 and math.isnan(stat([]).mean)
