# Rule: the options every live daemon shares (its server, the team's mission clock, the
# scenario and seed that rebuild the same ground truth everywhere), defined once.
"""Shared command-line options of ``auvwm vehicle``, ``auvwm allocator``, ``auvwm monitor``."""

from __future__ import annotations

import argparse
import math
import threading
from typing import TYPE_CHECKING

from auvwm.live.daemon_loop import RetryingWorldModel
from wm_client.clock import MissionClock
from wm_client.credentials import Credentials, load_credentials
from wm_server.arg_types import (
    MAX_TARGETS,
    endpoint,
    finite_float,
    positive_float,
    seed_int,
    target_count,
    vehicle_id,
)
from wm_server.json_log import EventLog, add_log_level_argument, configure_logging

if TYPE_CHECKING:  # the mission modules pull in numpy/scikit-learn: import them lazily
    from mission.scenario import Scenario


def add_clock_arguments(parser: argparse.ArgumentParser) -> None:
    """``--mission-start``, ``--time-scale`` (give every daemon of a team the same) and
    ``--log-level``."""
    parser.add_argument("--mission-start", type=finite_float, default=None, metavar="EPOCH",
                        help="wall-clock epoch second of mission time 0 (default: now)")
    parser.add_argument("--time-scale", type=positive_float, default=1.0,
                        help="mission seconds per wall second")
    add_log_level_argument(parser)


def add_scenario_arguments(parser: argparse.ArgumentParser, *, with_targets: bool) -> None:
    """``--scenario``, ``--seed``, ``--method`` (and ``--targets``)."""
    parser.add_argument("--scenario", default=None, metavar="NAME|FILE",
                        help="packaged scenario name or a TOML file (default: paper)")
    parser.add_argument("--seed", type=seed_int, default=1, help="mission seed (ground truth)")
    parser.add_argument("--method", default=None,
                        choices=("efficient", "greedy", "improved", "auction"),
                        help="allocation method (default: the scenario's)")
    if with_targets:
        parser.add_argument("--targets", type=target_count, default=None,
                            help=f"number of targets, 1 to {MAX_TARGETS} (default: the "
                                 "scenario's)")


def add_credentials_argument(parser: argparse.ArgumentParser, role: str) -> None:
    """``--credentials FILE``: how this daemon authenticates to servers run with --auth."""
    parser.add_argument("--credentials", default=None, metavar="FILE",
                        help="credentials file ('user:password', see `auvwm auth init`) for "
                             f"servers started with --auth; this daemon needs the {role} role")


def credentials_of(args: argparse.Namespace) -> Credentials | None:
    """The ``--credentials`` file's credentials (None without one); CredentialsError (a
    ValueError) if it is unusable, so a daemon fails at start with the reason."""
    path = getattr(args, "credentials", None)
    return None if path is None else load_credentials(path)


def add_server_arguments(parser: argparse.ArgumentParser) -> None:
    """``--vehicle``, ``--connect``, ``--prefix``, ``--timeout-s``, ``--credentials``."""
    parser.add_argument("--vehicle", type=vehicle_id, required=True,
                        help="this vehicle's id (e.g. iauv1)")
    parser.add_argument("--connect", type=endpoint, required=True, metavar="ENDPOINT",
                        help="this vehicle's world-model server, e.g. tcp/127.0.0.1:7447")
    parser.add_argument("--prefix", default="auvwm", help="Zenoh key prefix")
    parser.add_argument("--timeout-s", type=positive_float, default=5.0,
                        help="wall seconds to wait for one server reply")
    add_credentials_argument(parser, "planner")


def mission_clock(args: argparse.Namespace) -> MissionClock:
    """The team's clock from ``--mission-start`` and ``--time-scale``; ValueError if bad."""
    scale = float(args.time_scale)
    if not math.isfinite(scale) or scale <= 0:
        raise ValueError(f"--time-scale must be a positive number, got {args.time_scale}")
    start = args.mission_start
    if start is not None and not math.isfinite(start):
        raise ValueError(f"--mission-start must be a finite epoch second, got {start}")
    return MissionClock(start, scale)


def mission_scenario(args: argparse.Namespace) -> Scenario:
    """The scenario with ``--method``/``--targets`` applied (``MissionConfig.resolved``)."""
    from mission.config import MissionConfig
    from mission.scenario import load_scenario

    return MissionConfig(load_scenario(args.scenario), seed=args.seed, method=args.method,
                         targets=getattr(args, "targets", None)).resolved()


def own_server_client(args: argparse.Namespace, stop: threading.Event, log: EventLog,
                      credentials: Credentials | None) -> RetryingWorldModel:
    """The daemon's world model: its own server (``--connect``), retried across restarts,
    as ``credentials`` (read with ``credentials_of`` while the options are checked, so a
    bad file is a one-line error, not a traceback)."""
    from wm_client.client import ZenohClient

    return RetryingWorldModel(
        lambda: ZenohClient(args.connect, args.vehicle, prefix=args.prefix,
                            timeout_s=args.timeout_s, credentials=credentials),
        args.vehicle, stop, log,
    )


def daemon_log(component: str, vehicle: str | None,
               args: argparse.Namespace) -> EventLog:
    """The daemon's event log; library loggers go to stderr in the same schema."""
    configure_logging(component, vehicle=vehicle, level=args.log_level)
    return EventLog(component, vehicle, level=args.log_level)


def report_bad_options(exc: Exception, log: EventLog) -> int:
    """Log a daemon's option error (event ``bad_options``); returns exit code 2."""
    log("bad_options", "error", error=str(exc))
    return 2
