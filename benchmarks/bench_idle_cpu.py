# Rule: a benchmark, not a test: it launches a real local team and reads the kernel's CPU
# accounting of every process of it (/proc/<pid>/stat), so the figure includes everything
# the team costs: servers, link drivers, proxy, vehicles, allocator, monitor, launcher.
"""CPU used by an idle 3-vehicle live team, as % of one core.

    .venv/bin/python benchmarks/bench_idle_cpu.py [--time-scale 1] [--window-s 30]

"Idle" is a team at time scale 1 after start-up: the mission runs in real time, so the
vehicles wake every few seconds, the servers exchange a packet per TDMA slot, the monitor
polls, and nothing else happens. Goal: under 30 % of one core for all daemons together.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
COMPOSE = ROOT / "deploy" / "docker-compose.yml"
TICKS_PER_S = os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float | None:
    """User + system CPU seconds of ``pid`` (None if it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / TICKS_PER_S


def _state(run_dir: Path) -> dict[str, Any] | None:
    try:
        state: dict[str, Any] = json.loads((run_dir / "team.json").read_text())
    except (OSError, ValueError):
        return None
    return state


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--time-scale", type=float, default=1.0)
    parser.add_argument("--window-s", type=float, default=30.0)
    parser.add_argument("--warmup-s", type=float, default=10.0)
    parser.add_argument("--targets", type=int, default=10)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-idle-") as tmp:
        run_dir = Path(tmp) / "run"
        cmd = [sys.executable, "-m", "auvwm.cli", "team", "up", str(COMPOSE), "--no-color",
               "--run-dir", str(run_dir), "--time-scale", str(args.time_scale),
               "--targets", str(args.targets), "--lead-s", "5"]
        with (Path(tmp) / "team.log").open("w") as log:
            launcher = subprocess.Popen(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT,
                                        start_new_session=True)
            try:
                deadline = time.monotonic() + 60
                while time.monotonic() < deadline:
                    state = _state(run_dir)
                    if state and all(s["state"] == "running"
                                     for s in state["services"].values()):
                        break
                    time.sleep(0.2)
                else:
                    print("the team did not start in 60 s", file=sys.stderr)
                    return 1
                time.sleep(args.warmup_s)
                state = _state(run_dir) or {}
                pids = {n: s["pid"] for n, s in state["services"].items() if s["pid"]}
                pids["(launcher)"] = launcher.pid
                before = {n: cpu_s(p) for n, p in pids.items()}
                t0 = time.monotonic()
                time.sleep(args.window_s)
                after = {n: cpu_s(p) for n, p in pids.items()}
                wall_s = time.monotonic() - t0
            finally:
                launcher.send_signal(signal.SIGTERM)
                launcher.wait(timeout=60)
    print(f"idle team, time scale {args.time_scale:g}, {wall_s:.1f} s window "
          f"(% of one core)")
    total = 0.0
    for name in sorted(pids):
        b, a = before[name], after[name]
        if a is None or b is None:
            print(f"  {name:<16} (exited during the window)")
            continue
        share = 100.0 * (a - b) / wall_s
        total += share
        print(f"  {name:<16} {share:6.2f} %")
    print(f"  {'TOTAL':<16} {total:6.2f} %   (goal < 30 %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
