# Rule: `auvwm replay` rebuilds one vehicle's world model at a mission time from a mission
# log alone, in the real store implementation, and prints it. It never runs a mission.
"""``auvwm replay DIR --at T --vehicle V``: a vehicle's world model at time T, from a log."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from wm_server.arg_types import check_empty_dir, vehicle_id

COMMAND = "replay"
HELP = ("Rebuild a vehicle's world model at a mission time from a mission log (`auvwm mission "
        "--log` or `auvwm team up --log`).")


def _time(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    if math.isnan(value) or value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0 seconds, got {text}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``auvwm replay``."""
    parser.add_argument("log_dir", metavar="DIR", help="the mission log directory")
    parser.add_argument("--vehicle", type=vehicle_id, required=True,
                        help="whose world model (e.g. iauv1)")
    parser.add_argument("--at", type=_time, default=math.inf, metavar="T",
                        help="mission time in seconds (default: the end of the log)")
    parser.add_argument("--data-dir", default=None, metavar="DIR",
                        help="rebuild into a durable store in this new (missing or empty) "
                             "directory instead of memory")
    parser.add_argument("--json", action="store_true", help="print the state as JSON")
    parser.add_argument("--plot", default=None, metavar="FILE",
                        help="also draw what the vehicle believes at T (tracks, targets, "
                             "assignments) to a .png, .svg or .pdf file")
    parser.add_argument("--scenario", default=None, metavar="NAME|FILE",
                        help="scenario of the plot's site outline and search pattern "
                             "(default: the one the log's mission.json names)")


def run(args: argparse.Namespace) -> int:
    """Rebuild and print; 2 on a bad log, vehicle or output path."""
    from mission.log import MissionLogError, replay_into, store_snapshot
    from wm_server.store import open_store

    if args.data_dir:  # checked before the store writes anything into it
        try:
            check_empty_dir(args.data_dir, "give a new or empty directory")
        except ValueError as exc:
            print(f"auvwm replay: error: --data-dir: {exc}", file=sys.stderr)
            return 2
    if args.plot is not None:
        from mission.plots import check_plot_path

        try:
            check_plot_path(args.plot)
        except ValueError as exc:
            print(f"auvwm replay: error: --plot: {exc}", file=sys.stderr)
            return 2
    try:
        store = open_store(Path(args.data_dir) if args.data_dir else None)
    except OSError as exc:
        print(f"auvwm replay: error: --data-dir: cannot open a store in {args.data_dir!r}: "
              f"{exc.strerror or exc}", file=sys.stderr)
        return 2
    try:
        loaded = replay_into(store, args.log_dir, args.vehicle, args.at)
        snapshot = store_snapshot(store)
        if args.plot is not None:
            _plot(args, store, loaded)
    except MissionLogError as exc:
        print(f"auvwm replay: error: {exc}", file=sys.stderr)
        return 2
    finally:
        store.close()
    at = None if math.isinf(args.at) else args.at
    if args.json:
        print(json.dumps({"vehicle": args.vehicle, "at_s": at, "values": loaded,
                          "entities": snapshot}, sort_keys=True))
        return 0
    _print(snapshot, args.vehicle, at, loaded)
    return 0


def _show(value: Any) -> str:
    if isinstance(value, dict) and "ref" in value:
        return str(value["ref"])
    if isinstance(value, list):
        return "(" + ", ".join(f"{v:.1f}" for v in value) + ")"
    if isinstance(value, float):
        return f"{value:.2f}"
    return str(value)


def _print(snapshot: dict[str, dict[str, dict[str, Any]]], vehicle: str, at: float | None,
           loaded: int) -> None:
    from rich.console import Console
    from rich.table import Table

    when = "the end of the mission" if at is None else f"t = {at:g} s"
    table = Table(title=f"World model of {vehicle} at {when} ({loaded} values)")
    table.add_column("entity")
    table.add_column("class")
    table.add_column("latest values")
    for entity, props in snapshot.items():
        cls = str(props.get("type", {}).get("value", "?"))
        shown = "; ".join(f"{p}={_show(v['value'])} @{v['timestamp_s']:.0f}s"
                          for p, v in props.items() if p != "type")
        table.add_row(entity, cls, shown)
    Console().print(table)


def _plot(args: argparse.Namespace, store: Any, loaded: int) -> None:
    from mission.belief_plot import belief_picture, plot_beliefs
    from mission.log import MissionLogError, read_result
    from mission.scenario import ScenarioError, load_scenario
    from mission.search_sensor import lawnmower_waypoints

    name = args.scenario
    if name is None:
        try:
            name = read_result(args.log_dir).get("scenario")
        except MissionLogError:
            name = None
    area_side_m: float | None = None
    pattern: tuple[tuple[float, float], ...] = ()
    if isinstance(name, str) and name:
        try:
            scenario = load_scenario(name)
            area_side_m = scenario.area_side_m
            pattern = tuple((p[0], p[1]) for p in lawnmower_waypoints(scenario))
        except ScenarioError as exc:
            print(f"auvwm replay: the plot has no site outline: {exc}", file=sys.stderr)
    when = "the end of the log" if math.isinf(args.at) else f"t = {args.at:g} s"
    out = plot_beliefs(args.plot, belief_picture(store), vehicle=args.vehicle,
                       title=f"What {args.vehicle} believes at {when} ({loaded} values)",
                       area_side_m=area_side_m, search_pattern=pattern)
    print(f"plot written to {out}", file=sys.stderr)
