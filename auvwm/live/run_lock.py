# Rule: one launcher per run directory. `auvwm team up` holds an exclusive flock on
# <run-dir>/team.lock for its whole life; the kernel releases it when the launcher dies, so
# "is a team running here" is answered by the lock, never by a pid that may be reused.
"""The run directory's lock: refuse a second ``team up``, tell whether a team is running."""

from __future__ import annotations

import fcntl
import json
import os
import time
from pathlib import Path
from typing import IO, Any

from auvwm.live.team_address import follow_up

LOCK_FILE = "team.lock"
LOCK_ATTEMPTS = 5


class TeamAlreadyRunning(RuntimeError):
    """Another launcher holds the run directory; the message says which and what to do."""


def holder_text(info: dict[str, Any], run_dir: Path) -> str:
    parts = [f"a team is already running in {run_dir}"]
    details = []
    if info.get("project"):
        details.append(f"project {info['project']}")
    if info.get("pid"):
        details.append(f"launcher pid {info['pid']}")
    if isinstance(info.get("started_epoch_s"), int | float):
        started = time.strftime("%Y-%m-%d %H:%M:%S",
                                time.localtime(float(info["started_epoch_s"])))
        details.append(f"up since {started}")
    if details:
        parts.append(f" ({', '.join(details)})")
    project = info.get("project")
    down = follow_up("down", project if isinstance(project, str) else None, run_dir)
    parts.append(f"; stop it with `{down}`, or start another team with its own "
                 "--project-name or --run-dir")
    return "".join(parts)


def read_holder(run_dir: Path) -> dict[str, Any]:
    """What the lock's holder wrote into the lock file (empty if unreadable)."""
    try:
        data = json.loads((run_dir / LOCK_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


class RunDirLock:
    """The exclusive lock of one run directory, held until :meth:`release` or exit."""

    def __init__(self, run_dir: Path) -> None:
        self.run_dir = run_dir
        self._fh: IO[str] | None = None

    def acquire(self, project: str) -> RunDirLock:
        """Take the lock or raise TeamAlreadyRunning; records our pid and project in it."""
        self.run_dir.mkdir(parents=True, exist_ok=True)
        fh = (self.run_dir / LOCK_FILE).open("a+", encoding="utf-8")
        for attempt in range(LOCK_ATTEMPTS):
            try:
                fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if attempt + 1 == LOCK_ATTEMPTS:
                    fh.close()
                    raise TeamAlreadyRunning(
                        holder_text(read_holder(self.run_dir), self.run_dir)) from None
                time.sleep(0.1)  # `team status` holds a shared lock for an instant
        fh.seek(0)
        fh.truncate()
        fh.write(json.dumps({"pid": os.getpid(), "project": project,
                             "started_epoch_s": time.time()}))
        fh.flush()
        self._fh = fh
        return self

    def release(self) -> None:
        """Give the lock up (idempotent)."""
        if self._fh is not None:
            fcntl.flock(self._fh.fileno(), fcntl.LOCK_UN)
            self._fh.close()
            self._fh = None


def team_running(run_dir: Path) -> bool:
    """True if a launcher holds the lock of ``run_dir`` now."""
    path = run_dir / LOCK_FILE
    try:
        fh = path.open("r", encoding="utf-8")
    except OSError:
        return False
    with fh:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(fh.fileno(), fcntl.LOCK_UN)
        return False


def running_projects(root: Path) -> list[str]:
    """The names of the run dirs directly under ``root`` (the default run dirs' parent)
    whose launcher holds the lock now."""
    try:
        entries = sorted(root.iterdir())
    except OSError:
        return []
    return [entry.name for entry in entries if entry.is_dir() and team_running(entry)]
