# Rule: the paper's evaluation as data: a plan of missions over several seed sets, run in
# parallel by a module-level runner (picklable), one CSV row per mission, and statistics
# computed from those rows only. Figures, verdicts and the report are drawn from the same
# rows. Seeds inside the scenario's calibration range are refused here, once.
"""The paper's experiments 1 and 2 (and the TSP exercise): plan, run, CSV and statistics."""

from __future__ import annotations

import csv
import itertools
import math
import os
import signal
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mission.scenario import LINK_MODES, Scenario

PAPER_PACKET_ERROR_RATES = (0.0, 0.2, 0.4, 0.6, 0.8)
DEFAULT_SEED_SETS = (4000, 6000, 8000)
"""Base seeds of the evaluation's seed sets: far from the calibration range (90000-)."""
SEED_SET_SPAN = 1000
"""A seed set with base ``b`` uses seeds ``b`` to ``b + SEED_SET_SPAN - 1``."""
MAX_SETS = 300
"""At most this many target sets per experiment, so the experiments' seeds never meet."""
_OFFSETS = {1: 0, 2: 300, 3: 600}  # seed of set i of experiment e: base + offset + i
TSP_SWATH_FACTOR = 8.0
"""The TSP exercise: the paper scenario with a swath this many times wider..."""
TSP_TARGETS = 40
"""...and this many targets, so detections come faster than two vehicles inspect."""
TSP_METHODS = ("efficient",)
"""The TSP exercise runs the paper's method whose executors order by TSP (improved orders
the same way; greedy goes to the nearest target)."""

CSV_FIELDS = (
    "seed_set", "experiment", "method", "link_mode", "targets", "per", "set", "seed",
    "completed", "completion_time_s", "total_distance_m", "search_distance_m",
    "optimum_distance_m", "optimum_ratio", "first_detection_s", "last_detection_s",
    "packets_sent", "packets_delivered", "packets_lost", "bytes_sent", "inspections_spread",
    "plans", "plans_annealed", "largest_plan", "annealed_checked", "annealed_gap_mean",
    "annealed_gap_max",
)
"""Columns of ``missions.csv``; ``per`` is the mission's packet error rate (the results'
one short column name)."""
_INT_FIELDS = ("seed_set", "experiment", "targets", "set", "seed", "packets_sent",
               "packets_delivered", "packets_lost", "bytes_sent", "inspections_spread", "plans",
               "plans_annealed", "largest_plan", "annealed_checked")
_FLOAT_FIELDS = ("per", "completion_time_s", "total_distance_m", "search_distance_m",
                 "optimum_distance_m", "optimum_ratio", "first_detection_s", "last_detection_s",
                 "annealed_gap_mean", "annealed_gap_max")


class PlanError(ValueError):
    """An experiment plan that cannot be run as asked (the message says why)."""


@dataclass(frozen=True, slots=True)
class ExperimentPlan:
    """What ``auvwm experiment paper`` runs, for every base seed in ``seed_sets``:

    experiment 1: ``sets1`` sets of ``targets1`` targets at each rate in
    ``packet_error_rates``, every
    method on our link and the ``paper_like_methods`` on the paper-like link too;
    experiment 2: ``sets2`` sets of ``targets2`` targets at rate ``packet_error_rate2``, every
    method;
    experiment 3 (the TSP exercise): ``sets3`` sets of the TSP variant, ``TSP_METHODS``.
    Set ``i`` of an experiment uses the same seed for every rate, method and link mode.
    """

    methods: tuple[str, ...] = ("efficient", "greedy", "improved", "auction")
    seed_sets: tuple[int, ...] = DEFAULT_SEED_SETS
    sets1: int = 10
    targets1: int = 10
    packet_error_rates: tuple[float, ...] = PAPER_PACKET_ERROR_RATES
    paper_like_methods: tuple[str, ...] = ("efficient", "greedy")
    sets2: int = 10
    targets2: int = 20
    packet_error_rate2: float = 0.0
    sets3: int = 3

    def check(self, scenario: Scenario) -> None:
        """Raise PlanError if sets overlap or a seed lies in the calibration range."""
        for name, sets in (("sets1", self.sets1), ("sets2", self.sets2), ("sets3", self.sets3)):
            if not 0 <= sets <= MAX_SETS:
                raise PlanError(f"{name} must be between 0 and {MAX_SETS}, got {sets}")
        if not self.seed_sets:
            raise PlanError("give at least one seed set")
        bases = sorted(self.seed_sets)
        for a, b in itertools.pairwise(bases):
            if b - a < SEED_SET_SPAN:
                raise PlanError(f"seed sets {a} and {b} overlap: bases must be at least "
                                f"{SEED_SET_SPAN} apart")
        if scenario.calibration_seeds is not None:
            low, high = scenario.calibration_seeds
            for base in bases:
                if base <= high and base + SEED_SET_SPAN - 1 >= low:
                    raise PlanError(
                        f"seed set {base} ({base}-{base + SEED_SET_SPAN - 1}) overlaps the "
                        f"seeds {low}-{high} the scenario {scenario.name!r} was calibrated on; "
                        "pick other seeds")

    def seed(self, seed_set: int, experiment: int, set_index: int) -> int:
        """The seed of set ``set_index`` of ``experiment`` in the seed set ``seed_set``."""
        return seed_set + _OFFSETS[experiment] + set_index


@dataclass(frozen=True, slots=True)
class PlannedMission:
    """One mission of the plan (what a worker process needs, and nothing more)."""

    experiment: int
    method: str
    targets: int
    packet_error_rate: float
    set_index: int
    seed: int
    seed_set: int = DEFAULT_SEED_SETS[0]
    link_mode: str = "reliable"


def plan_missions(plan: ExperimentPlan) -> list[PlannedMission]:
    """Every mission of the plan, the longest (experiments 3 and 2) first."""
    out: list[PlannedMission] = []
    for base in plan.seed_sets:
        for i in range(plan.sets3):
            for method in (m for m in plan.methods if m in TSP_METHODS):
                out.append(PlannedMission(3, method, TSP_TARGETS, 0.0, i, plan.seed(base, 3, i),
                                          base))
        for i in range(plan.sets2):
            for method in plan.methods:
                out.append(PlannedMission(2, method, plan.targets2, plan.packet_error_rate2, i,
                                          plan.seed(base, 2, i), base))
    for base in plan.seed_sets:
        for per in sorted(plan.packet_error_rates, reverse=True):
            for i in range(plan.sets1):
                for mode in LINK_MODES:
                    methods = plan.methods if mode == "reliable" else tuple(
                        m for m in plan.paper_like_methods if m in plan.methods)
                    for method in methods:
                        out.append(PlannedMission(1, method, plan.targets1, per, i,
                                                  plan.seed(base, 1, i), base, mode))
    return out


def tsp_variant(scenario: Scenario) -> Scenario:
    """The TSP exercise's scenario: a ``TSP_SWATH_FACTOR`` times wider swath (lanes as
    far apart), so the survey is that much faster and targets pile up faster than the
    inspection vehicles clear them, and ``TSP_TARGETS`` targets."""
    swath_m = scenario.search_swath_m * TSP_SWATH_FACTOR
    return scenario.with_overrides(
        name=f"{scenario.name}, TSP exercise", search_swath_m=swath_m,
        search_lane_spacing_m=scenario.search_lane_spacing_m * TSP_SWATH_FACTOR,
        targets=TSP_TARGETS)


def run_planned(scenario: Scenario, planned: PlannedMission) -> dict[str, Any]:
    """Run one planned mission in the simulated driver; its CSV row."""
    from mission.sim_driver import MissionConfig, MissionRun
    from mission.tsp_exercise import plan_figures

    base = tsp_variant(scenario) if planned.experiment == 3 else scenario
    config = MissionConfig(base, seed=planned.seed, method=planned.method,
                           targets=planned.targets,
                           packet_error_rate=planned.packet_error_rate,
                           link_mode=planned.link_mode)
    mission = MissionRun(config.resolved(), config.seed)
    mission.run()
    s = mission.result().summary
    counts = [len(targets) for targets in s["inspected_by_vehicle"].values()]
    return {
        "seed_set": planned.seed_set, "experiment": planned.experiment,
        "method": planned.method, "link_mode": planned.link_mode,
        "targets": planned.targets, "per": planned.packet_error_rate,
        "set": planned.set_index,
        "seed": planned.seed, "completed": s["completed"],
        "completion_time_s": s["completion_time_s"], "total_distance_m": s["total_distance_m"],
        "search_distance_m": s["search_distance_m"],
        "optimum_distance_m": s["optimum_distance_m"], "optimum_ratio": s["optimum_ratio"],
        "first_detection_s": s["first_detection_s"], "last_detection_s": s["last_detection_s"],
        "packets_sent": s["packets_sent"], "packets_delivered": s["packets_delivered"],
        "packets_lost": s["packets_lost"], "bytes_sent": s["bytes_sent"],
        "inspections_spread": max(counts) - min(counts),
        **plan_figures(mission, check_gaps=planned.experiment == 3),
    }


Runner = Callable[[Scenario, PlannedMission], dict[str, Any]]
Progress = Callable[[int, int], None]


def run_experiment(scenario: Scenario, plan: ExperimentPlan, *, workers: int | None = None,
                   runner: Runner = run_planned,
                   progress: Progress | None = None) -> list[dict[str, Any]]:
    """Run every planned mission (in ``workers`` processes; 1 runs in this process).

    Rows come back in plan order whatever order the workers finish in. Raises PlanError
    (before running anything) if the plan is not allowed for this scenario.
    """
    plan.check(scenario)
    return run_missions(scenario, plan_missions(plan), runner, workers=workers,
                        progress=progress)


def run_missions(scenario: Scenario, missions: Sequence[Any],
                 runner: Callable[[Scenario, Any], dict[str, Any]], *,
                 workers: int | None = None, progress: Progress | None = None,
                 done_before: int = 0, total: int | None = None) -> list[dict[str, Any]]:
    """``runner(scenario, m)`` for every mission of ``missions`` (picklable values), in
    ``workers`` processes (1: in this process); rows in the order of ``missions``.
    ``progress(done, total)`` counts from ``done_before`` up to ``total``."""
    workers = (os.cpu_count() or 1) if workers is None else workers
    rows: list[dict[str, Any] | None] = [None] * len(missions)
    done = done_before
    total = len(missions) if total is None else total
    if workers <= 1:
        for index, planned in enumerate(missions):
            rows[index] = runner(scenario, planned)
            done += 1
            if progress:
                progress(done, total)
    else:
        pool = ProcessPoolExecutor(max_workers=workers, initializer=_worker_start)
        try:
            futures = {pool.submit(runner, scenario, p): i for i, p in enumerate(missions)}
            for future in as_completed(futures):
                rows[futures[future]] = future.result()
                done += 1
                if progress:
                    progress(done, total)
        except BaseException:
            # Ctrl-C (or a failed mission): drop the queued missions rather than run them
            # all on the way out, as leaving a plain `with` block would.
            pool.shutdown(wait=True, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
    return [r for r in rows if r is not None]


def _worker_start() -> None:
    """Worker start-up: Ctrl-C reaches the whole process group, but only the parent acts
    on it (it cancels what is queued; the workers finish the mission in hand and exit);
    a parent killed outright (SIGTERM, SIGKILL) takes its workers with it."""
    from wm_server.sparql_child import die_with_parent

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent()


def write_csv(path: str | Path, rows: Iterable[Mapping[str, Any]],
              fields: Sequence[str] = CSV_FIELDS) -> Path:
    """One line per mission, columns ``fields`` (other keys are left out)."""
    out = Path(path)
    with out.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(fields), extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow(row)
    return out


def read_csv(path: str | Path) -> list[dict[str, Any]]:
    """Rows of a CSV written by :func:`write_csv`, with numbers parsed."""
    rows: list[dict[str, Any]] = []
    with Path(path).open(newline="", encoding="utf-8") as fh:
        for raw in csv.DictReader(fh):
            row: dict[str, Any] = dict(raw)
            for key in _INT_FIELDS:
                row[key] = int(raw[key])
            for key in _FLOAT_FIELDS:
                row[key] = float(raw[key]) if raw[key] not in ("", "None") else None
            row["completed"] = raw["completed"] == "True"
            rows.append(row)
    return rows


@dataclass(frozen=True, slots=True)
class Stat:
    """Mean and sample standard deviation (n - 1) of a group; ``n`` values."""

    mean: float
    std: float
    n: int


def stat(values: Sequence[float]) -> Stat:
    """Mean and sample standard deviation (0 for a single value; NaN for none)."""
    n = len(values)
    if n == 0:
        return Stat(math.nan, math.nan, 0)
    mean = sum(values) / n
    var = sum((v - mean) ** 2 for v in values) / (n - 1) if n > 1 else 0.0
    return Stat(mean, math.sqrt(var), n)


GroupKey = tuple[int, int, str, str, float]
"""(seed set, experiment, method, link mode, rate)."""


@dataclass(frozen=True, slots=True)
class GroupStats:
    """Statistics of one (seed set, experiment, method, link mode, rate) group, over its
    completed missions."""

    seed_set: int
    experiment: int
    method: str
    link_mode: str
    per: float
    missions: int
    completed: int
    time_min: Stat
    distance_m: Stat
    ratio: Stat
    copies_lost_share: Stat
    inspections_spread: Stat


def group_rows(rows: Iterable[Mapping[str, Any]]) -> dict[GroupKey, list[Mapping[str, Any]]]:
    """Rows by (seed set, experiment, method, link mode, rate), in that order."""
    groups: dict[GroupKey, list[Mapping[str, Any]]] = {}
    for row in rows:
        key = (int(row.get("seed_set", 0)), int(row["experiment"]), str(row["method"]),
               str(row.get("link_mode", "reliable")), float(row["per"]))
        groups.setdefault(key, []).append(row)
    return dict(sorted(groups.items()))


def aggregate(rows: Iterable[Mapping[str, Any]]) -> list[GroupStats]:
    """Statistics of every group of :func:`group_rows`, over its completed missions."""
    out = []
    for (seed_set, experiment, method, mode, per), members in group_rows(rows).items():
        done = [r for r in members if r["completed"]]
        out.append(GroupStats(
            seed_set=seed_set, experiment=experiment, method=method, link_mode=mode, per=per,
            missions=len(members), completed=len(done),
            time_min=stat([float(r["completion_time_s"]) / 60.0 for r in done]),
            distance_m=stat([float(r["total_distance_m"]) for r in done]),
            ratio=stat([float(r["optimum_ratio"]) for r in done
                        if r["optimum_ratio"] is not None]),
            copies_lost_share=stat([
                int(r["packets_lost"]) / (int(r["packets_lost"]) + int(r["packets_delivered"]))
                for r in members if int(r["packets_lost"]) + int(r["packets_delivered"]) > 0]),
            inspections_spread=stat([float(r["inspections_spread"]) for r in done]),
        ))
    return out
