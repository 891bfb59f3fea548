# Rule: the commands that act on a team someone else launched (`team down`, `team logs`,
# `team restart`) go through what that launcher left in its run directory: the lock, the
# state file, the log files and the control mailbox. They never guess at processes: a pid
# is signalled only while it runs the argv the state file recorded for it.
"""``auvwm team down``, ``team logs`` and ``team restart``."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import time
from pathlib import Path
from typing import IO, Any

from auvwm.live import control
from auvwm.live.logs import service_log_path
from auvwm.live.processes import runs_argv, stop_groups
from auvwm.live.project import default_run_dir
from auvwm.live.run_lock import read_holder, running_projects, team_running
from auvwm.live.state import read_state
from auvwm.live.team_address import follow_up, no_team_text

STATE_FILE = "team.json"
LOG_DIR = "logs"


class AdminError(RuntimeError):
    """A team command that cannot be carried out; the message says why."""


def has_run(run_dir: Path) -> bool:
    """True if a team was ever launched in ``run_dir`` (its state file or lock is there)."""
    return (run_dir / STATE_FILE).exists() or team_running(run_dir)


def absent_text(project: str | None, run_dir: Path) -> str:
    """Why nothing was found: no team ``project`` in ``run_dir``, and the teams that do run
    (looked up beside it when it is the project's default run dir)."""
    running: list[str] = []
    if project is not None and default_run_dir(project).resolve() == run_dir.resolve():
        running = running_projects(run_dir.resolve().parent)
    return no_team_text(project, run_dir, running)


def _state(run_dir: Path) -> dict[str, Any]:
    try:
        return read_state(run_dir / STATE_FILE)
    except (OSError, ValueError):
        return {}


def _our_pids(state: dict[str, Any]) -> list[int]:
    pids = []
    for svc in (state.get("services") or {}).values():
        pid = svc.get("pid")
        if pid and runs_argv(int(pid), [str(a) for a in svc.get("argv", [])]):
            pids.append(int(pid))
    return pids


def leftovers_refusal(run_dir: Path) -> str | None:
    """Why ``team up`` must not start in ``run_dir`` (processes of an earlier team whose
    launcher died still run there), or None."""
    state = _state(run_dir)
    leftovers = _our_pids(state)
    if not leftovers:
        return None
    project = state.get("project")
    down = follow_up("down", project if isinstance(project, str) else None, run_dir)
    return (f"processes of an earlier team in {run_dir} still run "
            f"(pids {', '.join(map(str, leftovers))}); stop them with `{down}`")


# ----------------------------------------------------------------------------- down


def down(run_dir: Path, *, timeout_s: float, remove_volumes: bool, out: IO[str],
         project: str | None = None) -> int:
    """Stop the team of ``run_dir`` (launcher first, then any orphaned service). With
    nothing to stop it says so and returns 0, as ``docker compose down`` does; it never
    claims to have stopped a team that was not running (``project``: the name asked for)."""
    if not has_run(run_dir):
        print(f"{absent_text(project, run_dir)}: nothing stopped", file=out)
        return 0
    stopped = False
    if team_running(run_dir):
        pid = int(read_holder(run_dir).get("pid") or _state(run_dir).get("launcher_pid") or 0)
        if pid <= 0:
            raise AdminError(f"a team holds {run_dir} but its launcher pid is not recorded")
        print(f"stopping the team in {run_dir} (launcher pid {pid})", file=out)
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGTERM)
        deadline = time.monotonic() + timeout_s
        while team_running(run_dir) and time.monotonic() < deadline:
            time.sleep(0.1)
        if team_running(run_dir):
            print(f"the launcher did not stop in {timeout_s:g} s: killing it", file=out)
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        stopped = True
    orphans = _our_pids(_state(run_dir))
    if orphans:
        print(f"stopping {len(orphans)} process(es) left by a launcher that died: "
              f"{', '.join(map(str, orphans))}", file=out)
        stop_groups(orphans, grace_s=10.0)
        stopped = True
    if remove_volumes:
        shutil.rmtree(run_dir / "volumes", ignore_errors=True)
        print(f"removed the volumes in {run_dir / 'volumes'}", file=out)
    if stopped:
        print("team is down", file=out)
    else:
        name = _state(run_dir).get("project") or project
        named = f"team {name!r}" if name else "the team"
        print(f"{named} was not running in {run_dir}: nothing stopped", file=out)
    return 0


# ----------------------------------------------------------------------------- logs


def _services(run_dir: Path) -> list[str]:
    return sorted(_state(run_dir).get("services") or {})


def logs(run_dir: Path, service: str | None, *, follow: bool, tail: int | None,
         out: IO[str], poll_s: float = 0.2, project: str | None = None) -> int:
    """Print a service's log (or every service's); with ``follow``, until the team stops.
    AdminError if no team (``project``: the name asked for) ever ran in ``run_dir``."""
    log_dir = run_dir / LOG_DIR
    if not has_run(run_dir) and not log_dir.exists():
        raise AdminError(absent_text(project, run_dir))
    path = service_log_path(log_dir, service)
    known = _services(run_dir)
    if service is not None and service not in known and not path.exists():
        listed = ", ".join(known) if known else "none recorded"
        raise AdminError(f"no service {service!r} in the team of {run_dir} (services: {listed})")
    if not path.exists() and not follow:
        raise AdminError(f"no logs in {log_dir} (has `auvwm team up` run with this run dir?)")
    prefix = f"{service} | " if service else ""
    position = 0
    if path.exists():
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines(keepends=True)
        shown = lines if tail is None else lines[len(lines) - min(tail, len(lines)):]
        out.writelines(prefix + line for line in shown)
        out.flush()
        position = path.stat().st_size
    if not follow:
        return 0
    pending = b""
    try:
        while True:
            running = team_running(run_dir)
            chunk = b""
            if path.exists():
                with path.open("rb") as fh:
                    fh.seek(position)
                    chunk = fh.read()
                position += len(chunk)
            pending += chunk
            *complete, pending = pending.split(b"\n")
            for raw in complete:
                out.write(prefix + raw.decode("utf-8", errors="replace") + "\n")
            out.flush()
            if not chunk and not running:
                return 0
            if not chunk:
                time.sleep(poll_s)
    except KeyboardInterrupt:
        return 0


# ----------------------------------------------------------------------------- restart


def restart(run_dir: Path, service: str, *, timeout_s: float, out: IO[str],
            project: str | None = None) -> int:
    """Ask the running launcher to restart ``service``; prints its new pid."""
    if not has_run(run_dir):
        raise AdminError(absent_text(project, run_dir))
    if not team_running(run_dir):
        raise AdminError(f"no team is running in {run_dir}")
    known = _services(run_dir)
    if known and service not in known:
        raise AdminError(f"no service {service!r} (services: {', '.join(known)})")
    try:
        answer = control.send_request(run_dir, {"op": "restart", "service": service}, timeout_s)
    except control.ControlError as exc:
        raise AdminError(str(exc)) from None
    if not answer.get("ok"):
        raise AdminError(str(answer.get("error", "the launcher refused")))
    print(f"{service} restarted (pid {answer.get('pid')})", file=out)
    return 0
