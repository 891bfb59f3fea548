# Rule: `team up --detach` has checked everything a launch needs in the foreground (so
# errors reach the user's terminal), then starts the real launcher as a background process
# in its own session and returns once every service has started, or says why not.
"""Starting a team's launcher in the background and waiting for it to be up."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from auvwm.live.run_lock import holder_text, read_holder, team_running
from auvwm.live.state import read_state
from auvwm.live.team_address import follow_up
from auvwm.live.team_admin import leftovers_refusal

LAUNCH_FILE = "launch.json"
LAUNCHER_LOG = "launcher.log"
STATE_FILE = "team.json"


def _launch_args(args: argparse.Namespace, compose: Path, run_dir: Path) -> dict[str, Any]:
    data = {k: v for k, v in vars(args).items() if not k.startswith("_")}
    data.update(detach=False, launch_file=None, no_color=True, compose=str(compose.resolve()),
                run_dir=str(run_dir.resolve()))
    for key in ("log", "scenario"):
        if data.get(key):
            data[key] = str(Path(data[key]).resolve())
    return data


def _tail(path: Path, lines: int = 30) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return ""


def _started(state: dict[str, Any] | None, pid: int) -> bool:
    if not state or state.get("launcher_pid") != pid:
        return False
    services = state.get("services") or {}
    return bool(services) and all(s.get("state") != "waiting" for s in services.values())


def detach(args: argparse.Namespace, compose: Path, run_dir: Path, *, project: str) -> int:
    """Run ``team up`` (its flags already checked) in the background; 0 once every
    service started. The commands it prints reach this team (``project`` in ``run_dir``)."""
    if team_running(run_dir):
        print(f"auvwm team up: {holder_text(read_holder(run_dir), run_dir)}", file=sys.stderr)
        return 2
    refusal = leftovers_refusal(run_dir)  # before the state file that records them goes
    if refusal:
        print(f"auvwm team up: {refusal}", file=sys.stderr)
        return 2
    run_dir.mkdir(parents=True, exist_ok=True)
    launch = run_dir / LAUNCH_FILE
    launch.write_text(json.dumps(_launch_args(args, compose, run_dir), indent=1), "utf-8")
    (run_dir / STATE_FILE).unlink(missing_ok=True)
    log_path = run_dir / LAUNCHER_LOG
    with log_path.open("wb") as log:
        proc = subprocess.Popen(
            [sys.executable, "-m", "auvwm.cli", "team", "up", "--launch-file", str(launch)],
            stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
            start_new_session=True)
    try:
        return _wait_until_started(args, proc, run_dir, log_path, project)
    except KeyboardInterrupt:  # the launcher is in its own session: it carries on
        print(f"\nauvwm team up: interrupted while waiting; the team keeps starting in the "
              f"background (launcher pid {proc.pid}); stop it with "
              f"`{follow_up('down', project, run_dir)}`", file=sys.stderr)
        return 130


def _wait_until_started(args: argparse.Namespace, proc: subprocess.Popen[bytes],
                        run_dir: Path, log_path: Path, project: str) -> int:
    deadline = time.monotonic() + args.wait_timeout_s
    state: dict[str, Any] | None = None
    while True:
        code = proc.poll()
        if code is not None:
            print(f"auvwm team up: the launcher exited with code {code}:\n{_tail(log_path)}",
                  file=sys.stderr)
            return code or 1
        try:
            state = read_state(run_dir / STATE_FILE)
        except (OSError, ValueError):
            state = None
        if _started(state, proc.pid):
            break
        if time.monotonic() > deadline:
            print(f"auvwm team up: not every service started within {args.wait_timeout_s:g} s; "
                  f"the launcher (pid {proc.pid}) keeps trying: see "
                  f"`{follow_up('status', project, run_dir)}`",
                  file=sys.stderr)
            return 1
        time.sleep(0.1)
    assert state is not None
    print(f"team {state.get('project')} is up in the background (launcher pid {proc.pid}, "
          f"run dir {run_dir})")
    for name, svc in (state.get("services") or {}).items():
        print(f"  {name:<18} {svc.get('state')}")
    for vehicle, url in (state.get("dashboards") or {}).items():
        print(f"dashboard of {vehicle}: {url}")
    print(f"`{follow_up('status', project, run_dir)}`, "
          f"`{follow_up('logs', project, run_dir, ('[SERVICE]', '--follow'))}`, "
          f"`{follow_up('down', project, run_dir)}`")
    return 0
