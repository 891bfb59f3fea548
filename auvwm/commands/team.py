# Rule: `auvwm team` runs a compose file's services as local processes (no Docker) and
# manages them like `docker compose`: up (attached or --detach), down, status, logs,
# restart. Parsing, localization, supervision and the run directory's lock live in
# auvwm.live; this module maps flags to the compose file's variables and prints.
"""``auvwm team up|down|status|logs|restart``: a whole team on one machine."""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from auvwm.live.argv import option
from auvwm.live.compose import ComposeError, ComposeProject
from auvwm.live.localize import LocalPlan
from auvwm.live.project import default_run_dir, project_name
from wm_client.clock import MissionClock
from wm_server.arg_types import (
    MAX_TARGETS,
    non_negative_float,
    positive_float,
    positive_int,
    seed_int,
    target_count,
)
from wm_server.link.flags import packet_error_rate_arg

COMMAND = "team"
HELP = ("Run a team's compose file as local processes: team up [--detach], down, status, "
        "logs, restart.")

DEFAULT_COMPOSE = Path("deploy") / "docker-compose.yml"
STATE_FILE = "team.json"


def _add_location(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-p", "--project-name", default=None,
                        help="the team's name (default: COMPOSE_PROJECT_NAME, the compose "
                             "file's `name:`, else its folder's name); picks the run dir")
    parser.add_argument("--run-dir", default=None,
                        help="volumes, secrets, logs and state (default: "
                             f"{default_run_dir('<project>')})")
    parser.add_argument("-f", "--file", dest="compose_file", default=None,
                        help=f"compose file (default: {DEFAULT_COMPOSE}, here or in the source "
                             "tree); only its name is read")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``team up``, ``down``, ``status``, ``logs`` and ``restart``."""
    sub = parser.add_subparsers(dest="team_command", metavar="ACTION")
    sub.required = True
    fmt = argparse.ArgumentDefaultsHelpFormatter
    up = sub.add_parser("up", help="start every service and supervise it until the mission ends",
                        formatter_class=fmt)
    up.add_argument("compose", nargs="?", default=None,
                    help=f"compose file (default: {DEFAULT_COMPOSE}, here or in the source tree)")
    up.add_argument("--packet-error-rate", type=packet_error_rate_arg, default=None,
                    metavar="P", help="probability each receiver loses a packet, in [0, 1] "
                                      "(default: the compose file's AUVWM_PACKET_ERROR_RATE)")
    up.add_argument("--time-scale", type=positive_float, default=None,
                    help="mission seconds per wall second (default: the compose file's)")
    up.add_argument("--method", default=None,
                    choices=("efficient", "greedy", "improved", "auction"),
                    help="allocation method (default: the compose file's)")
    up.add_argument("--targets", type=target_count, default=None,
                    help=f"number of targets, 1 to {MAX_TARGETS} (default: the compose file's)")
    up.add_argument("--seed", type=seed_int, default=None,
                    help="mission and channel seed (default: the compose file's)")
    up.add_argument("--scenario", default=None, metavar="NAME|FILE",
                    help="packaged scenario name or a TOML file (default: the compose file's)")
    up.add_argument("--time-limit-s", type=positive_float, default=None,
                    help="mission seconds after which the monitor gives up "
                         "(default: the compose file's)")
    up.add_argument("--lead-s", type=non_negative_float, default=12.0,
                    help="wall seconds from launch to mission time 0 (lets every daemon start)")
    up.add_argument("-p", "--project-name", default=None,
                    help="the team's name (default: COMPOSE_PROJECT_NAME, the compose file's "
                         "`name:`, else its folder's name); picks the run dir")
    up.add_argument("--run-dir", default=None,
                    help=f"volumes, secrets, logs and state (default: "
                         f"{default_run_dir('<project>')})")
    up.add_argument("--profile", action="append", default=[], metavar="NAME",
                    help="also start the services of this compose profile (repeatable)")
    up.add_argument("--fail", action="append", default=[], metavar="VEHICLE@T",
                    help="kill every process of VEHICLE (server, vehicle, allocator) for good "
                         "at mission time T seconds; repeatable (the monitor is told, so it "
                         "applies the completion rule for lost vehicles)")
    up.add_argument("--keep-data", action="store_true",
                    help="keep the servers' stores from an earlier run (default: start empty)")
    up.add_argument("--exit-code-from", default=None,
                    help="service whose exit ends the team (default: x-auvwm exit-code-from)")
    up.add_argument("--log", default=None, metavar="DIR",
                    help="write a live mission log (every value each server stores, with its "
                         "receipt time) to DIR, for `auvwm replay` and `auvwm dashboard --log`")
    up.add_argument("--dashboard", action="store_true",
                    help="also run one web dashboard per vehicle and print their URLs")
    up.add_argument("-d", "--detach", action="store_true",
                    help="run the team in the background and return once every service started")
    up.add_argument("--wait-timeout-s", type=positive_float, default=120.0,
                    help="with --detach: how long to wait for every service to start")
    up.add_argument("--no-color", action="store_true", help="no coloured service names")
    up.add_argument("--launch-file", default=None, help=argparse.SUPPRESS)
    down = sub.add_parser("down", help="stop a running team (its launcher and every service)",
                          formatter_class=fmt)
    _add_location(down)
    down.add_argument("-v", "--volumes", action="store_true",
                      help="also remove the servers' stores and the results")
    down.add_argument("--timeout-s", type=positive_float, default=60.0,
                      help="how long the launcher may take to stop its services")
    status = sub.add_parser("status", help="show services and what each server holds and heard",
                            formatter_class=fmt)
    _add_location(status)
    status.add_argument("--json", action="store_true", help="print one JSON object")
    status.add_argument("--timeout-s", type=positive_float, default=2.0, help="per server query")
    logs = sub.add_parser("logs", help="print the logs of every service, or of one",
                          formatter_class=fmt)
    _add_location(logs)
    logs.add_argument("service", nargs="?", default=None, help="one service (default: all)")
    logs.add_argument("--follow", action="store_true", help="keep printing until the team stops")
    logs.add_argument("--tail", type=positive_int, default=None, metavar="N",
                      help="only the last N lines already written")
    restart = sub.add_parser("restart", help="stop one service of a running team and start it "
                                             "again", formatter_class=fmt)
    _add_location(restart)
    restart.add_argument("service", help="the service to restart")
    restart.add_argument("--timeout-s", type=positive_float, default=60.0,
                         help="how long to wait for the launcher's answer")


def _run_dir(args: argparse.Namespace, compose: Path) -> tuple[str, Path]:
    """(project name, run dir) from the flags; ValueError on a bad project name."""
    project = project_name(args.project_name, compose, os.environ)
    return project, Path(args.run_dir) if args.run_dir else default_run_dir(project)


def run(args: argparse.Namespace) -> int:
    """Dispatch to the chosen action."""
    if args.team_command == "up":
        return _up(args)
    return _admin(args)


def _admin(args: argparse.Namespace) -> int:
    from auvwm.live import team_admin
    from auvwm.live.team_status import collect, print_status

    action = args.team_command
    try:
        name, run_dir = _run_dir(args, _find_compose(args.compose_file))
        project = None if args.run_dir else name  # --run-dir: the name played no part
        if action == "down":
            return team_admin.down(run_dir, timeout_s=args.timeout_s,
                                   remove_volumes=args.volumes, out=sys.stdout,
                                   project=project)
        if action == "logs":
            return team_admin.logs(run_dir, args.service, follow=args.follow, tail=args.tail,
                                   out=sys.stdout, project=project)
        if action == "restart":
            return team_admin.restart(run_dir, args.service, timeout_s=args.timeout_s,
                                      out=sys.stdout, project=project)
        if not team_admin.has_run(run_dir):
            print(f"auvwm team status: no team state: "
                  f"{team_admin.absent_text(project, run_dir)}", file=sys.stderr)
            return 2
        try:
            report = collect(run_dir, args.timeout_s)
        except (OSError, ValueError) as exc:
            print(f"auvwm team status: no team state in {run_dir}: {exc}", file=sys.stderr)
            return 2
    except (team_admin.AdminError, ValueError) as exc:
        print(f"auvwm team {action}: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(report, default=str))
    else:
        print_status(report, run_dir, sys.stdout)
    return 0


# ---------------------------------------------------------------------------- team up


def _find_compose(given: str | None) -> Path:
    if given is not None:
        return Path(given)
    here = Path.cwd() / DEFAULT_COMPOSE
    if here.exists():
        return here
    return Path(__file__).resolve().parents[2] / DEFAULT_COMPOSE


def overrides_env(args: argparse.Namespace, now_epoch_s: float) -> dict[str, str]:
    """The compose variables set by ``team up`` flags; ValueError names a bad flag."""
    env: dict[str, str] = {}
    if args.packet_error_rate is not None:
        env["AUVWM_PACKET_ERROR_RATE"] = repr(float(args.packet_error_rate))
    if args.time_scale is not None:
        if not math.isfinite(args.time_scale) or args.time_scale <= 0:
            raise ValueError(f"--time-scale must be positive, got {args.time_scale}")
        env["AUVWM_TIME_SCALE"] = repr(float(args.time_scale))
    if args.method is not None:
        env["AUVWM_METHOD"] = args.method
    if args.targets is not None:
        if args.targets < 1:
            raise ValueError(f"--targets must be at least 1, got {args.targets}")
        env["AUVWM_TARGETS"] = str(args.targets)
    if args.seed is not None:
        env["AUVWM_SEED"] = str(args.seed)
    if args.scenario is not None:
        env["AUVWM_SCENARIO"] = _checked_scenario(args.scenario)
    failures = getattr(args, "fail", None) or []
    if failures:
        from mission.faults import FaultError, fault_plan

        try:
            plan = fault_plan(failures)
        except FaultError as exc:
            raise ValueError(f"--fail: {exc}") from None
        env["AUVWM_FAIL"] = ",".join(f"{f.vehicle}@{f.at_s!r}" for f in plan.failures)
    if args.time_limit_s is not None:
        if not math.isfinite(args.time_limit_s) or args.time_limit_s <= 0:
            raise ValueError(f"--time-limit-s must be positive, got {args.time_limit_s}")
        env["AUVWM_TIME_LIMIT_S"] = repr(float(args.time_limit_s))
    if not math.isfinite(args.lead_s) or args.lead_s < 0:
        raise ValueError(f"--lead-s must be >= 0, got {args.lead_s}")
    env["AUVWM_MISSION_START"] = f"{now_epoch_s + args.lead_s:.3f}"
    return env


def _team_clock(state: dict[str, Any]) -> Callable[[], float] | None:
    """The team's mission time (for the launcher's log), if its start and scale are known."""
    start, scale = state.get("mission_start_epoch_s"), state.get("time_scale")
    if not isinstance(start, float) or not isinstance(scale, float) or not scale > 0:
        return None
    return MissionClock(start, scale).now_s


def _json_or_text(text: str) -> Any:
    try:
        return json.loads(text)
    except ValueError:
        return text


def _checked_scenario(name_or_path: str) -> str:
    """A packaged scenario name as given, or a scenario file as an absolute path; loaded
    once here so a typo stops ``team up`` before any daemon starts (ValueError)."""
    from mission.scenario import is_scenario_name, load_scenario

    load_scenario(name_or_path)
    return name_or_path if is_scenario_name(name_or_path) else str(Path(name_or_path).resolve())


def services_of_vehicle(commands: Mapping[str, Sequence[str]],
                        vehicle: str) -> tuple[str, ...]:
    """Every service (of ``commands``: name -> command line) that runs on ``vehicle`` (its
    ``--vehicle``). A dashboard watching the vehicle is the operator's, not the vehicle's:
    it stays up."""
    from auvwm.live.plan_extras import DASHBOARD_PREFIX

    return tuple(sorted(name for name, argv in commands.items()
                        if option(argv, "--vehicle") == vehicle
                        and not name.startswith(DASHBOARD_PREFIX)))


def _failure_targets(commands: Mapping[str, Sequence[str]],
                     failures: list[str]) -> list[tuple[float, str, tuple[str, ...]]]:
    """(mission time, vehicle, its services) of each ``--fail``; ValueError if a failure
    names a vehicle no service runs on."""
    from mission.faults import fault_plan

    targets = []
    for failure in fault_plan(failures).failures:
        services = services_of_vehicle(commands, failure.vehicle)
        if not services:
            raise ValueError(f"--fail {failure.vehicle}@{failure.at_s:g}: no service of the "
                             f"compose file runs on vehicle {failure.vehicle!r}")
        targets.append((failure.at_s, failure.vehicle, services))
    return targets


def _schedule_failures(supervisor: Any, plan: LocalPlan, failures: list[str]) -> None:
    commands = {name: svc.argv for name, svc in plan.services.items()}
    for at_s, vehicle, services in _failure_targets(commands, failures):
        supervisor.fail_at(at_s, vehicle, services)


def _exit_service(args: argparse.Namespace, project: ComposeProject) -> str | None:
    """The service whose exit ends the team; ValueError if its profile is not active."""
    extension = project.extensions.get("x-auvwm") or {}
    exit_from = args.exit_code_from or extension.get("exit-code-from")
    if exit_from in project.inactive:
        raise ValueError(f"the team ends with service {exit_from!r} (exit-code-from), "
                         "which is in a profile that is not active: activate it with "
                         "--profile, or choose another --exit-code-from")
    return None if exit_from is None else str(exit_from)


def _result_path(plan: LocalPlan, service: str | None, container_path: str | None) -> Path | None:
    if service is None or not container_path or service not in plan.services:
        return None
    for mount in plan.services[service].spec.mounts:
        target = mount.target.rstrip("/")
        if mount.kind == "volume" and container_path.startswith(target + "/"):
            return plan.run_dir / "volumes" / mount.source / container_path[len(target) + 1:]
    return None


def _up(args: argparse.Namespace) -> int:
    from auvwm.live.run_lock import RunDirLock, TeamAlreadyRunning
    from auvwm.live.team_admin import leftovers_refusal

    if args.launch_file:  # the background launcher of `team up --detach`
        args = argparse.Namespace(**json.loads(Path(args.launch_file).read_text("utf-8")))
    compose = _find_compose(args.compose)
    try:
        project, run_dir = _run_dir(args, compose)
    except ValueError as exc:
        print(f"auvwm team up: {exc}", file=sys.stderr)
        return 2
    try:  # before anything is created: a refused `team up` leaves no run dir behind
        _check_up(args, compose)
    except (ValueError, ComposeError) as exc:
        print(f"auvwm team up: {exc}", file=sys.stderr)
        return 2
    if args.detach:
        from auvwm.live.detach import detach

        return detach(args, compose, run_dir, project=project)
    lock = RunDirLock(run_dir)
    try:
        lock.acquire(project)
    except TeamAlreadyRunning as exc:
        print(f"auvwm team up: {exc}", file=sys.stderr)
        return 2
    try:
        refusal = leftovers_refusal(run_dir)
        if refusal:
            print(f"auvwm team up: {refusal}", file=sys.stderr)
            return 2
        return _up_locked(args, compose, project, run_dir)
    finally:
        lock.release()


def _check_up(args: argparse.Namespace, compose: Path) -> None:
    """Raise ValueError/ComposeError if ``team up`` with these flags could not start.
    It only reads, so a refusal leaves nothing behind (no run dir, no lock)."""
    from auvwm.live.compose import load_compose

    env = {**os.environ, **overrides_env(args, time.time())}
    project = load_compose(compose, env, tuple(args.profile))
    _exit_service(args, project)
    commands = {name: spec.command for name, spec in project.services.items()}
    _failure_targets(commands, getattr(args, "fail", None) or [])


def _up_locked(args: argparse.Namespace, compose: Path, project_name: str,
               run_dir: Path) -> int:
    from auvwm.live.compose import ComposeError, load_compose
    from auvwm.live.localize import localize
    from auvwm.live.plan_extras import plan_scenario, servers_of, with_dashboards, with_live_log
    from auvwm.live.supervisor import Supervisor, TeamFailed
    from mission.live_log import start_live_log

    now = time.time()
    try:
        env = dict(os.environ)
        overrides = overrides_env(args, now)
        env.update(overrides)
        project = load_compose(compose, env, tuple(args.profile))
        extension = dict(project.extensions.get("x-auvwm") or {})
        workdir = (project.base_dir / str(extension.get("workdir", "."))).resolve()
        if not args.keep_data:
            shutil.rmtree(run_dir / "volumes", ignore_errors=True)
        shutil.rmtree(run_dir / "logs", ignore_errors=True)
        plan = localize(project, run_dir, workdir=workdir, base_env=env)
        log_dir = Path(args.log).resolve() if args.log else None
        if log_dir is not None:
            start_live_log(log_dir, {"live": True, "project": project_name,
                                     "compose_file": str(compose.resolve()),
                                     "scenario": plan_scenario(plan), "settings": overrides})
            plan = with_live_log(plan, log_dir)
        dashboards: dict[str, str] = {}
        if args.dashboard:
            plan, dashboards = with_dashboards(plan)
        exit_from = _exit_service(args, project)
        result = _result_path(plan, exit_from, extension.get("result-file"))
        if result is not None and result.exists():
            result.unlink()
        state_extra = {
            "project": project_name,
            "compose_file": str(compose.resolve()),
            "mission_start_epoch_s": float(overrides["AUVWM_MISSION_START"]),
            "time_scale": float(env.get("AUVWM_TIME_SCALE", "nan")),
            "overrides": overrides,
            "servers": servers_of(plan),
            "dashboards": dashboards,
            "inactive_services": list(project.inactive),
            "log_dir": str(log_dir) if log_dir else None,
            "result_file": str(result) if result else None,
        }
        supervisor = Supervisor(
            plan, out=sys.stdout, exit_code_from=exit_from, state_path=run_dir / STATE_FILE,
            state_extra=state_extra, color=sys.stdout.isatty() and not args.no_color,
            log_dir=run_dir / "logs", control_dir=run_dir,
            clock=_team_clock(state_extra),
        )
        _schedule_failures(supervisor, plan, getattr(args, "fail", None) or [])
    except (ValueError, ComposeError, TeamFailed, OSError) as exc:
        print(f"auvwm team up: {exc}", file=sys.stderr)
        return 2
    supervisor.install_signal_handlers()
    for vehicle, url in dashboards.items():
        supervisor.log("dashboard", vehicle=vehicle, url=url)
    code = supervisor.run()
    if result is not None and result.exists():
        text = result.read_text(encoding="utf-8").strip()
        parsed = _json_or_text(text)
        supervisor.log("mission_result", result=parsed)
        if isinstance(parsed, dict):
            from auvwm.live.result_line import result_line

            print(result_line(parsed, code), file=sys.stderr, flush=True)
        if log_dir is not None:
            _finish_live_log(log_dir, text)
    return code


def _finish_live_log(log_dir: Path, result_text: str) -> None:
    from mission.live_log import finish_live_log

    try:
        result: Any = json.loads(result_text)
    except ValueError:
        return
    if isinstance(result, dict):
        finish_live_log(log_dir, result)
