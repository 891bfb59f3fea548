# Rule: `auvwm experiment paper` runs the paper's evaluation through mission.experiment
# and writes what it measured (CSV, figures, report) into --out; it computes nothing itself.
"""``auvwm experiment paper``: the paper's experiments 1 and 2, CSV, figures and report."""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time
from pathlib import Path

from mission.experiment import DEFAULT_SEED_SETS, PAPER_PACKET_ERROR_RATES, SEED_SET_SPAN
from mission.scenario import DETECTION_MODES
from wm_server.arg_types import MAX_TARGETS, non_negative_int, positive_int, target_count
from wm_server.link.flags import packet_error_rate_arg

COMMAND = "experiment"


def _default_count() -> int:
    from mission.experiment import ExperimentPlan, plan_missions

    return len(plan_missions(ExperimentPlan(methods=_methods(_default_methods()))))


def _help() -> str:
    return (f"Reproduce the paper's evaluation ({_default_count()} simulated missions with the "
            "defaults: experiments 1 and 2 and the TSP exercise on three seed sets) with CSV, "
            "figures, claim verdicts and report.")


def _rates(text: str) -> tuple[float, ...]:
    try:
        values = tuple(packet_error_rate_arg(part) for part in text.split(",") if part.strip())
    except argparse.ArgumentTypeError as exc:
        raise argparse.ArgumentTypeError(f"bad rate list {text!r}: {exc}") from None
    if not values:
        raise argparse.ArgumentTypeError("give at least one rate, e.g. 0,0.4,0.8")
    return values


def _seeds(text: str) -> tuple[int, ...]:
    try:
        values = tuple(int(part) for part in text.split(",") if part.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"bad seed list {text!r}: want integers") from None
    if not values or len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(f"bad seed list {text!r}: give distinct integers")
    return values


def _seed_sets(args: argparse.Namespace) -> tuple[int, ...]:
    bases: tuple[int, ...] = args.seed
    if args.seed_sets is None:
        return bases if len(bases) > 1 else tuple(bases[0] + k * SEED_SET_SPAN
                                                  for k in range(3))
    if len(bases) > 1 and args.seed_sets != len(bases):
        raise ValueError(f"--seed-sets {args.seed_sets} disagrees with {len(bases)} --seed bases")
    return tuple(bases[0] + k * SEED_SET_SPAN for k in range(args.seed_sets)) if len(
        bases) == 1 else bases


def _methods(text: str) -> tuple[str, ...]:
    values = tuple(part.strip() for part in text.split(",") if part.strip())
    for method in values:
        if method not in ("efficient", "greedy", "improved", "auction"):
            raise argparse.ArgumentTypeError(
                f"unknown method {method!r}; choose from efficient, greedy, improved, auction")
    if not values:
        raise argparse.ArgumentTypeError("give at least one method")
    return values


def _default_methods() -> str:
    from planner.knowledge import METHODS

    return ",".join(m for m in ("efficient", "greedy", "improved", "auction") if m in METHODS)


def _output_dir(text: str) -> Path | None:
    """The results folder, created before the long work; None (after one line on stderr)
    if it cannot be."""
    from wm_server.arg_types import prepare_output_dir

    try:
        return prepare_output_dir(text)
    except ValueError as exc:
        print(f"auvwm experiment: error: {exc}", file=sys.stderr)
        return None


HELP = _help()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``auvwm experiment``."""
    parser.add_argument("which", choices=("paper", "faults"),
                        help="paper: the paper's experiments 1 and 2; faults: every method x "
                             "rate x fault (lost leader, lost or cut-off inspection vehicle)")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="where the CSV, figures and report go (default docs/results, "
                             "faults: docs/results/faults)")
    parser.add_argument("--seeds", type=positive_int, default=10,
                        help="faults: seeds (target sets) per method, rate and fault")
    parser.add_argument("--scenario", default=None, metavar="NAME|FILE",
                        help="packaged scenario name or a TOML file (default: paper)")
    parser.add_argument("--workers", type=positive_int, default=os.cpu_count() or 1,
                        help="parallel worker processes")
    parser.add_argument("--methods", type=_methods, default=None,
                        help="comma-separated methods (default: efficient, greedy, improved and "
                             "the leaderless auction)")
    parser.add_argument("--sets1", type=positive_int, default=10,
                        help="experiment 1: number of target sets")
    parser.add_argument("--targets1", type=target_count, default=10,
                        help=f"experiment 1 (and faults): targets per set, 1 to {MAX_TARGETS}")
    parser.add_argument("--packet-error-rates", type=_rates, default=PAPER_PACKET_ERROR_RATES,
                        metavar="P,P,...",
                        help="experiment 1: comma-separated packet error rates, each in [0, 1]")
    parser.add_argument("--sets2", type=positive_int, default=10,
                        help="experiment 2: number of target sets")
    parser.add_argument("--targets2", type=target_count, default=20,
                        help=f"experiment 2: targets per set (rate 0), 1 to {MAX_TARGETS}")
    parser.add_argument("--sets3", type=non_negative_int, default=3,
                        help="TSP exercise: target sets per seed set (0 skips it)")
    parser.add_argument("--seed", type=_seeds, default=",".join(map(str, DEFAULT_SEED_SETS)),
                        metavar="BASES",
                        help="comma-separated base seeds, one seed set each; a single base N "
                             "means --seed-sets sets N, N+1000, ...")
    parser.add_argument("--seed-sets", type=positive_int, default=None, metavar="K",
                        help="with a single --seed base: how many seed sets (default: 3)")
    parser.add_argument("--no-paper-like", action="store_true",
                        help="experiment 1 without the paper-like link mode")
    parser.add_argument("--detection", choices=DETECTION_MODES, default=None,
                        help="search sensor (default: the scenario's)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _progress_bar(title: str):  # type: ignore[no-untyped-def]
    from rich.progress import (
        BarColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(TextColumn(title), BarColumn(),
                    TextColumn("{task.completed}/{task.total} missions"),
                    TimeElapsedColumn(), TimeRemainingColumn())


def _run_faults(args: argparse.Namespace) -> int:
    from mission.fault_experiment import (
        FAULT_RATES,
        FAULT_SEED_BASE,
        run_fault_experiment,
        write_fault_csv,
    )
    from mission.fault_report import render_fault_report, write_fault_figure
    from mission.scenario import ScenarioError, load_scenario

    try:
        scenario = load_scenario(args.scenario)
    except ScenarioError as exc:
        print(f"auvwm experiment: error: {exc}", file=sys.stderr)
        return 2
    methods = args.methods if args.methods is not None else ("efficient", "greedy", "improved",
                                                             "auction")
    rates = (args.packet_error_rates if args.packet_error_rates != PAPER_PACKET_ERROR_RATES
             else FAULT_RATES)
    base_seed = FAULT_SEED_BASE if tuple(args.seed) == tuple(DEFAULT_SEED_SETS) else args.seed[0]
    out = _output_dir(args.out or "docs/results/faults")
    if out is None:
        return 2
    started = time.perf_counter()
    kwargs = {"base_seed": base_seed, "workers": args.workers}
    if args.no_progress:
        rows = run_fault_experiment(scenario, methods, rates, args.seeds, args.targets1,
                                    **kwargs)
    else:
        with _progress_bar("fault experiment") as progress:
            task = progress.add_task("faults", total=None)

            def report(done: int, total: int) -> None:
                progress.update(task, completed=done, total=total)

            rows = run_fault_experiment(scenario, methods, rates, args.seeds, args.targets1,
                                        progress=report, **kwargs)
    wall_s = time.perf_counter() - started
    write_fault_csv(out / "missions.csv", rows)
    figure = write_fault_figure(out, rows, methods, rates)
    command = "auvwm experiment " + " ".join(shlex.quote(a) for a in _argv_tail())
    (out / "report.md").write_text(
        render_fault_report(rows, methods, rates, command=command, wall_s=wall_s,
                            seeds=range(base_seed, base_seed + args.seeds)), encoding="utf-8")
    incomplete = sum(1 for r in rows if not r["completed"])
    print(f"{len(rows)} missions in {wall_s:.1f} s ({incomplete} incomplete); wrote "
          f"{out / 'missions.csv'}, {figure}, {out / 'report.md'}")
    return 0


def run(args: argparse.Namespace) -> int:
    """Run the plan and write ``missions.csv``, figures and ``report.md``."""
    if args.which == "faults":
        return _run_faults(args)
    if args.out is None:
        args.out = "docs/results"
    from mission.experiment import (
        ExperimentPlan,
        PlanError,
        plan_missions,
        run_experiment,
        write_csv,
    )
    from mission.report import render_report
    from mission.report_figures import write_figures, write_mission_figure
    from mission.scenario import ScenarioError, load_scenario

    methods = args.methods if args.methods is not None else _methods(_default_methods())
    try:
        scenario = load_scenario(args.scenario)
        if args.detection is not None:
            scenario = scenario.with_overrides(detection=args.detection)
        plan = ExperimentPlan(methods=methods, seed_sets=_seed_sets(args), sets1=args.sets1,
                              targets1=args.targets1,
                              packet_error_rates=args.packet_error_rates, sets2=args.sets2,
                              targets2=args.targets2, sets3=args.sets3,
                              paper_like_methods=() if args.no_paper_like
                              else ("efficient", "greedy"))
        plan.check(scenario)
    except (ScenarioError, PlanError, ValueError) as exc:
        print(f"auvwm experiment: error: {exc}", file=sys.stderr)
        return 2
    total = len(plan_missions(plan))
    print(f"{total} missions: seed sets {', '.join(map(str, plan.seed_sets))}, "
          f"methods {', '.join(methods)}", file=sys.stderr)
    out = _output_dir(args.out)
    if out is None:
        return 2
    started = time.perf_counter()
    if args.no_progress:
        rows = run_experiment(scenario, plan, workers=args.workers)
    else:
        from rich.progress import (
            BarColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        with Progress(TextColumn("{task.description}"), BarColumn(),
                      TextColumn("{task.completed}/{task.total} missions"),
                      TimeElapsedColumn(), TimeRemainingColumn()) as progress:
            task = progress.add_task("paper experiment", total=None)

            def report(done: int, total: int) -> None:
                progress.update(task, completed=done, total=total)

            rows = run_experiment(scenario, plan, workers=args.workers, progress=report)
    wall_s = time.perf_counter() - started
    write_csv(out / "missions.csv", rows)
    figures = write_figures(out, rows)
    first = next((r for r in rows if r["experiment"] == 2), None)
    if first is not None:
        figures.append(write_mission_figure(out, scenario, seed=int(first["seed"]),
                                            method=str(first["method"]),
                                            targets=int(first["targets"]),
                                            packet_error_rate=float(first["per"])))
    command = "auvwm experiment " + " ".join(shlex.quote(a) for a in _argv_tail())
    (out / "report.md").write_text(
        render_report(rows, scenario, wall_s=wall_s, command=command, workers=args.workers),
        encoding="utf-8")
    incomplete = sum(1 for r in rows if not r["completed"])
    paper_like = sum(1 for r in rows if not r["completed"] and r["link_mode"] == "paper-like")
    print(f"{len(rows)} missions in {wall_s:.1f} s ({incomplete} incomplete, {paper_like} of "
          "them on the paper-like link); wrote "
          f"{out / 'missions.csv'}, {', '.join(str(f) for f in figures)}, {out / 'report.md'}")
    return 0


def _argv_tail() -> list[str]:
    argv = sys.argv
    if "experiment" in argv:
        return argv[argv.index("experiment") + 1:]
    return ["paper"]
