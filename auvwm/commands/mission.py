# Rule: `auvwm mission` only parses flags, runs one mission in the simulated driver, and
# presents the result (rich summary, JSON, plot, log). All behaviour is in mission/.
"""``auvwm mission``: one simulated archaeology mission."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from typing import Any

from wm_server.arg_types import (
    MAX_TARGETS,
    check_empty_dir,
    positive_int,
    prepare_output_dir,
    seed_int,
    target_count,
)
from wm_server.link.flags import packet_error_rate_arg

COMMAND = "mission"
HELP = "Run one archaeology mission in the simulated driver and summarise it."
METHODS = ("efficient", "greedy", "improved", "auction")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``auvwm mission``."""
    parser.add_argument("--method", choices=METHODS, default=None,
                        help="allocation method (default: the scenario's)")
    parser.add_argument("--targets", type=target_count, default=None,
                        help=f"number of targets, 1 to {MAX_TARGETS} (default: the scenario's)")
    parser.add_argument("--inspection-vehicles", type=positive_int, default=None,
                        help="number of inspection vehicles (default: the scenario's)")
    parser.add_argument("--packet-error-rate", type=packet_error_rate_arg, default=None,
                        metavar="P", help="probability each receiver loses a packet, in [0, 1] "
                                          "(default: the scenario's [link] packet_error_rate)")
    parser.add_argument("--seed", type=seed_int, default=1, help="seed of targets and channel")
    parser.add_argument("--scenario", default=None, metavar="NAME|FILE",
                        help="packaged scenario name or a TOML file (default: paper)")
    parser.add_argument("--relay", action=argparse.BooleanOptionalAction, default=True,
                        help="vehicles forward values a peer wants and lacks (store and "
                             "forward); --no-relay: only the writer sends its values")
    parser.add_argument("--json", action="store_true", help="print the result as one JSON object")
    parser.add_argument("--plot", default=None, metavar="FILE",
                        help="draw vehicle tracks and targets (like the paper's Fig. 1) to a "
                             ".png, .svg or .pdf file")
    parser.add_argument("--log", default=None, metavar="DIR",
                        help="write the mission log (every value and when it reached each "
                             "vehicle) for `auvwm replay` into DIR, which must be new or empty "
                             "unless --force")
    parser.add_argument("--force", action="store_true",
                        help="with --log: replace a log (or anything else) already in DIR")
    parser.add_argument("--fail", action="append", default=[], metavar="VEHICLE@T",
                        help="VEHICLE and everything on it stops for good at mission time T "
                             "seconds (repeatable), e.g. --fail sauv1@900")
    parser.add_argument("--partition", action="append", default=[], metavar="VEHICLE@T0-T1",
                        help="VEHICLE hears nobody and nobody hears it from T0 to T1 mission "
                             "seconds (repeatable), e.g. --partition iauv2@500-1400")


def run(args: argparse.Namespace) -> int:
    """Run the mission; 0 if it completed, 1 if it hit the time limit, 2 on bad input."""
    from mission.faults import FaultError, fault_plan
    from mission.log import write_log
    from mission.scenario import ScenarioError, load_scenario
    from mission.sim_driver import MissionConfig, run_mission

    # every output is checked before the simulation, not after it
    for option, value, check in (("--plot", args.plot, _check_plot),
                                 ("--log", args.log, _log_dir_check(args.force))):
        if value is None:
            continue
        try:
            check(value)
        except ValueError as exc:
            print(f"auvwm mission: error: {option}: {exc}", file=sys.stderr)
            return 2
    try:
        scenario = load_scenario(args.scenario)
        faults = fault_plan(args.fail, args.partition)
        config = MissionConfig(scenario, seed=args.seed, method=args.method,
                               targets=args.targets,
                               packet_error_rate=args.packet_error_rate,
                               inspection_vehicles=args.inspection_vehicles,
                               relay=args.relay, faults=faults)
        faults.check_team([v.vehicle for v in config.resolved().vehicles()])
    except (ScenarioError, FaultError) as exc:
        print(f"auvwm mission: error: {exc}", file=sys.stderr)
        return 2
    started = time.perf_counter()
    result = run_mission(config)
    wall_s = time.perf_counter() - started
    if args.log is not None:
        write_log(args.log, result.summary, result.receipts)
    if args.plot is not None:
        from mission.plots import plot_mission

        s = result.summary
        resolved = result.scenario or scenario
        plot_mission(args.plot, area_side_m=resolved.area_side_m, tracks=result.tracks,
                     targets=result.targets, assignees=result.assignees,
                     title=f"{s['method']}, {s['targets']} targets, "
                           f"PER {s['packet_error_rate']:.1f}, seed {s['seed']}")
    if args.json:
        print(json.dumps(result.summary, sort_keys=True))
    else:
        _print_summary(result.summary, wall_s, args)
    return 0 if result.completed else 1


def _log_dir_check(force: bool) -> Callable[[str], object]:
    """``--log``: refuse a directory that already holds something (an earlier log is
    not overwritten by accident) unless ``--force``, then create it."""
    def check(path: str) -> object:
        if not force:
            check_empty_dir(path, "pass --force to overwrite it")
        return prepare_output_dir(path)

    return check


def _check_plot(path: str) -> object:
    from mission.plots import check_plot_path

    return check_plot_path(path)


def _print_summary(s: dict[str, Any], wall_s: float, args: argparse.Namespace) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    done = s["completion_time_s"]
    state = (f"[green]completed in {done / 60:.2f} min[/green]" if s["completed"]
             else f"[red]NOT completed by the {s['time_limit_s'] / 60:.0f} min limit[/red]")
    link = f"PER {s['packet_error_rate']:.2f}"
    if s.get("range_model"):
        link = (f"range-limited channel (max {s['range_model']['max_range_m']:g} m) + {link}")
    console.print(f"[bold]Mission[/bold] {s['scenario']}: {s['method']}, {s['targets']} "
                  f"targets, {s['inspection_vehicles']} inspection vehicles, {link}, "
                  f"seed {s['seed']}: {state} "
                  f"(simulated in {wall_s:.2f} s)")
    console.print(f"Inspection vehicles travelled [bold]{s['total_distance_m']:.1f} m[/bold] "
                  f"(offline optimum {s['optimum_distance_m']:.1f} m, ratio "
                  f"{s['optimum_ratio']:.3f}); the search vehicle {s['search_distance_m']:.1f} m.")
    vehicles = Table(title="Vehicles")
    for col in ("vehicle", "dist. m", "inspected", "pkts sent", "bytes sent", "pkts heard",
                "classified"):
        vehicles.add_column(col, justify="right" if col != "vehicle" else "left")
    for v, dist in s["distance_per_vehicle_m"].items():
        link = s["link_by_vehicle"].get(v, {})
        vehicles.add_row(v, f"{dist:.1f}", str(len(s["inspected_by_vehicle"].get(v, []))),
                         str(link.get("packets_sent", 0)), str(link.get("bytes_sent", 0)),
                         str(link.get("packets_received", 0)),
                         f"{s['classified_counts'].get(v, 0)}/{s['targets']}")
    console.print(vehicles)
    latency = Table(title="Knowledge latency to the other vehicles (value timestamp → arrival)")
    for col in ("knowledge", "copies", "mean (s)", "max (s)"):
        latency.add_column(col, justify="right" if col != "knowledge" else "left")
    for prop, row in s["knowledge_latency_s"].items():
        latency.add_row(prop, f"{row['count']:.0f}", f"{row['mean_s']:.1f}", f"{row['max_s']:.1f}")
    for hops, row in s["knowledge_latency_by_hops_s"].items():
        latency.add_row(f"  by {hops} hop(s)", f"{row['count']:.0f}", f"{row['mean_s']:.1f}",
                        f"{row['max_s']:.1f}")
    console.print(latency)
    if s["failures"] or s["partitions"] or s["leader_changes"]:
        faults = [f"{f['vehicle']} lost at {f['t_s']:.0f} s" for f in s["failures"]] + [
            f"{p['vehicle']} cut off {p['from_s']:.0f}-{p['to_s']:.0f} s"
            for p in s["partitions"]]
        console.print(f"Faults: {', '.join(faults) or 'none'}. Leader changes: "
                      + (", ".join(f"{c['vehicle']} term {c['term']} at {c['t']:.0f} s"
                                   for c in s["leader_changes"]) or "none")
                      + f"; {s['reassigned_tasks']} tasks reassigned; "
                      f"{s['targets_counted']} targets counted for completion.")
    console.print(f"Inspections: {s['duplicate_inspections']} duplicate, "
                  f"{s['stale_inspections']} stale; {s['suspicions']} suspicions of peers.")
    console.print(f"Relayed: {s['relayed_values']} value copies first reached a vehicle from "
                  "one that was not their source.")
    console.print(f"Link: {s['packets_sent']} packets sent, {s['packets_delivered']} copies "
                  f"delivered, {s['packets_lost']} lost; {s['bytes_sent']} bytes sent.")
    if args.log is None and args.plot is None:
        console.print("[dim]Try --plot mission.png, --log DIR then `auvwm replay DIR`, "
                      "--packet-error-rate 0.8, --json.[/dim]")
