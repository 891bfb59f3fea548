# Rule: the team lifecycle commands are driven as a user would, as `auvwm team ...`
# processes on a tiny compose file of `python -c` services, and checked through what they
# print and what the OS says; every wait is a condition with a deadline.
"""``team up`` lock, ``--detach``, ``down``, ``status``, ``logs``, ``restart``, projects."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from auvwm.live.processes import pid_alive
from auvwm.live.run_lock import team_running
from tests.helpers.waiting import wait_for

pytestmark = [pytest.mark.live, pytest.mark.timeout(300)]

ROOT = Path(__file__).resolve().parents[2]
COMPOSE = """
services:
  worker:
    command: [python, -c, "import time; print('worker up', flush=True); time.sleep(600)"]
    volumes: [data:/data]
    healthcheck:
      test: [CMD, python, -c, "pass"]
      interval: 30s
      start_interval: 100ms
    stop_grace_period: 5s
  job:
    command: [python, -c, "print('job done')"]
    depends_on: {worker: {condition: service_healthy}}
  never:
    profiles: [never]
    command: [python, -c, "import sys; sys.exit(9)"]
volumes:
  data: {}
"""


@pytest.fixture
def compose(tmp_path: Path) -> Path:
    path = tmp_path / "tiny" / "compose.yml"
    path.parent.mkdir()
    path.write_text(COMPOSE)
    return path


def _team(*argv: str, env: dict[str, str] | None = None,
          timeout_s: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "auvwm.cli", "team", *argv], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout_s,
                          env={**os.environ, **(env or {})}, stdin=subprocess.DEVNULL)


def _status(*where: str, env: dict[str, str] | None = None) -> dict[str, Any]:
    done = _team("status", "--json", *where, env=env)
    assert done.returncode == 0, done.stderr
    status: dict[str, Any] = json.loads(done.stdout)
    return status


def _service(status: dict[str, Any], name: str) -> dict[str, Any]:
    svc: dict[str, Any] = status["services"][name]
    return svc


def _healthy(*where: str) -> bool:
    return bool(_service(_status(*where), "worker")["health"] == "healthy")


def test_second_up_on_a_running_run_dir_is_refused_and_touches_nothing(tmp_path, compose):
    run_dir = tmp_path / "run"
    first = subprocess.Popen(
        [sys.executable, "-m", "auvwm.cli", "team", "up", str(compose), "--run-dir",
         str(run_dir), "--no-color"], cwd=ROOT, stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        wait_for(lambda: (run_dir / "team.json").exists() and _healthy("--run-dir",
                                                                         str(run_dir)),
                 30, "the first team to be healthy")
        marker = run_dir / "volumes" / "data" / "kept"
        marker.write_text("mine")
        second = _team("up", str(compose), "--run-dir", str(run_dir))
        assert second.returncode == 2
        assert f"a team is already running in {run_dir}" in second.stderr
        assert f"launcher pid {first.pid}" in second.stderr
        assert f"`auvwm team down --run-dir {run_dir}`" in second.stderr  # reaches it
        assert marker.read_text() == "mine"  # the running team's volume was not emptied
        assert _service(_status("--run-dir", str(run_dir)), "worker")["state"] == "running"
        down = _team("down", "--run-dir", str(run_dir))
        assert down.returncode == 0, down.stderr
        assert first.wait(timeout=30) == 130
        assert not team_running(run_dir)
    finally:
        if first.poll() is None:
            os.killpg(first.pid, signal.SIGKILL)
            first.wait()


def test_detach_status_logs_restart_down(tmp_path, compose):
    where = ("--run-dir", str(tmp_path / "run"))
    up = _team("up", str(compose), "--detach", *where)
    assert up.returncode == 0, up.stderr
    assert "is up in the background" in up.stdout
    try:
        wait_for(lambda: _healthy(*where), 30, "worker healthy")
        status = _status(*where)
        assert status["launcher_running"] is True
        worker = _service(status, "worker")
        assert worker["state"] == "running" and pid_alive(worker["pid"])
        wait_for(lambda: _service(_status(*where), "job")["state"] == "exited", 30, "job done")
        job = _service(_status(*where), "job")
        assert job["exit_code"] == 0 and job["health"] == "none"
        assert "never" not in status["services"]
        assert status["state"]["inactive_services"] == ["never"]
        text = _team("status", *where).stdout
        assert "exited (0)" in text and "healthy" in text

        logs = _team("logs", "worker", *where)
        assert logs.returncode == 0 and "worker | worker up" in logs.stdout
        wait_for(lambda: re.search(r"^job +\| job done$", _team("logs", *where).stdout, re.M),
                 20, "job's line in the log of every service")
        assert "no service 'nope'" in _team("logs", "nope", *where).stderr

        follower = subprocess.Popen(
            [sys.executable, "-m", "auvwm.cli", "team", "logs", "worker", "--follow", *where],
            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

        restarted = _team("restart", "worker", *where)
        assert restarted.returncode == 0, restarted.stderr
        new_pid = int(restarted.stdout.split("pid ")[1].rstrip(")\n"))
        assert new_pid != worker["pid"] and not pid_alive(worker["pid"])
        after = _service(_status(*where), "worker")
        assert after["pid"] == new_pid and after["restarts"] == 1
        bad = _team("restart", "nope", *where)
        assert bad.returncode == 2 and "no service 'nope'" in bad.stderr

        down = _team("down", *where)
        assert down.returncode == 0 and "team is down" in down.stdout
        again = _team("down", *where)  # nothing runs now: it must not claim to stop it
        assert again.returncode == 0 and "team is down" not in again.stdout, again.stdout
        assert f"was not running in {where[1]}: nothing stopped" in again.stdout, again.stdout
        out, _ = follower.communicate(timeout=30)  # --follow ends when the team stops
        assert follower.returncode == 0
        assert out.count("worker | worker up") == 2  # the first run and the restart
        status = _status(*where)
        assert status["launcher_running"] is False
        assert _service(status, "worker")["state"] == "stopped"
        assert _service(status, "worker")["health"] == "none"
        assert not pid_alive(new_pid)
        assert _team("restart", "worker", *where).returncode == 2
    finally:
        _team("down", *where)


def test_status_and_down_after_the_launcher_is_killed(tmp_path, compose):
    where = ("--run-dir", str(tmp_path / "run"))
    assert _team("up", str(compose), "-d", *where).returncode == 0
    try:
        wait_for(lambda: _healthy(*where), 30, "worker healthy")
        status = _status(*where)
        worker_pid = _service(status, "worker")["pid"]
        os.kill(int(status["state"]["launcher_pid"]), signal.SIGKILL)
        wait_for(lambda: not team_running(tmp_path / "run"), 10, "the lock to be released")
        status = _status(*where)
        assert _service(status, "worker")["state"] == "orphaned"
        again = _team("up", str(compose), *where)
        assert again.returncode == 2 and "still run" in again.stderr
        assert f"`auvwm team down --run-dir {where[1]}`" in again.stderr
        # --detach too: it used to delete the state file that records the orphans first,
        # so a second team started over the first one's processes and volumes
        again = _team("up", str(compose), "-d", *where)
        assert again.returncode == 2 and "still run" in again.stderr, again.stderr
        assert _service(_status(*where), "worker")["state"] == "orphaned"
        down = _team("down", *where)
        assert down.returncode == 0 and "left by a launcher that died" in down.stdout
        wait_for(lambda: not pid_alive(worker_pid), 15, "the orphan to stop")
        assert _service(_status(*where), "worker")["state"] == "gone"
    finally:
        _team("down", *where)


def test_two_projects_run_side_by_side(tmp_path, compose):
    env = {"TMPDIR": str(tmp_path)}
    try:
        for name in ("one", "two"):
            up = _team("up", str(compose), "-d", "--project-name", name, env=env)
            assert up.returncode == 0, up.stderr
            assert f"team {name} is up" in up.stdout
        for name in ("one", "two"):
            status = _status("-p", name, env=env)
            assert status["state"]["project"] == name
            assert status["state"]["run_dir"] == str(tmp_path / f"auvwm-{os.getuid()}" / name)
            assert _service(status, "worker")["state"] == "running"
        bad = _team("status", "-p", "Bad Name!", env=env)
        assert bad.returncode == 2 and "project name" in bad.stderr
    finally:
        for name in ("one", "two"):
            _team("down", "-p", name, env=env)
    for name in ("one", "two"):
        assert _status("-p", name, env=env)["launcher_running"] is False


def test_a_team_ending_with_an_inactive_service_is_refused(tmp_path, capsys):
    from auvwm.cli import main

    compose = tmp_path / "c.yml"
    compose.write_text("x-auvwm: {exit-code-from: monitor}\nservices:\n"
                       "  a: {command: [python, -c, pass]}\n"
                       "  monitor: {command: [python, -c, pass], profiles: [never]}\n")
    assert main(["team", "up", str(compose), "--run-dir", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "'monitor' (exit-code-from), which is in a profile that is not active" in err
    assert not (tmp_path / "run").exists()  # refused before the run dir was made


SERVER_COMPOSE = """
services:
  server-sauv1:
    command: [auvwm, server, --vehicle=sauv1, --data-dir=/data, --listen=tcp/0.0.0.0:7447]
    volumes: [data:/data]
    healthcheck:
      test: [CMD, auvwm, query, --connect, tcp/127.0.0.1:7447, --vehicle, sauv1, stats]
      interval: 30s
      start_interval: 200ms
volumes:
  data: {}
"""


def test_up_with_dashboards_prints_urls_that_serve_each_server(tmp_path):
    import urllib.request

    compose = tmp_path / "one" / "compose.yml"
    compose.parent.mkdir()
    compose.write_text(SERVER_COMPOSE)
    where = ("--run-dir", str(tmp_path / "run"))
    up = _team("up", str(compose), "-d", "--dashboard", *where)
    try:
        assert up.returncode == 0, up.stderr
        url = up.stdout.split("dashboard of sauv1: ")[1].split()[0]

        def config() -> dict[str, Any] | None:
            try:
                with urllib.request.urlopen(url + "api/config", timeout=2) as reply:
                    data: dict[str, Any] = json.loads(reply.read())
            except OSError:
                return None
            return data

        found = wait_for(config, 60, "the dashboard to answer")
        assert found is not None and found["vehicle"] == "sauv1" and found["mode"] == "live"
        dashboard = _service(_status(*where), "dashboard-sauv1")
        assert dashboard["state"] == "running"
        assert f"dashboard sauv1: {url}" in _team("status", *where).stdout
    finally:
        _team("down", *where)


def _printed_commands(stdout: str, action: str) -> list[list[str]]:
    """Every ``auvwm team ACTION ...`` command a launcher printed, as argv after ``team``."""
    import shlex

    found = re.findall(rf"auvwm team {action}\b[^`\n]*", stdout)
    return [shlex.split(text)[2:] for text in found]


def test_detach_prints_follow_ups_that_reach_the_same_team(tmp_path, compose):
    # A user copies the commands `team up --detach -p t2` printed. They used to lack
    # `-p t2`, so `team status` showed the default project (`deploy`) "not running" while
    # t2 ran, and `team down` would have stopped nothing. The folder-named project (no -p,
    # the compose file not the default one) is the same trap.
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {"TMPDIR": str(tmp)}
    for given, project in ((("-p", "t2"), "t2"), ((), "tiny")):
        up = _team("up", str(compose), "--detach", *given, env=env)
        try:
            assert up.returncode == 0, up.stderr
            statuses = _printed_commands(up.stdout, "status")
            downs = _printed_commands(up.stdout, "down")
            assert statuses and downs, up.stdout
            assert _printed_commands(up.stdout, "logs"), up.stdout
            for argv in statuses:  # run from the source tree, whose default project differs
                done = _team(*argv, "--json", env=env)
                assert done.returncode == 0, (argv, done.stderr)
                status = json.loads(done.stdout)
                assert status["state"]["project"] == project, (argv, up.stdout)
                assert status["launcher_running"] is True, argv
            down = _team(*downs[0], env=env)
            assert down.returncode == 0 and "team is down" in down.stdout, down.stdout
            assert _status("-p", project, env=env)["launcher_running"] is False
        finally:
            _team("down", "-p", project, env=env)


def test_down_status_logs_of_a_team_that_does_not_exist_say_so(tmp_path):
    # `team down -p NOSUCH` printed "team is down" (exit 0): the user believed they had
    # stopped their team. Like `docker compose down` on nothing it exits 0, but it must
    # say that nothing of that name ran, and where it looked.
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {"TMPDIR": str(tmp)}
    run_dir = tmp / f"auvwm-{os.getuid()}" / "nosuch"
    down = _team("down", "-p", "nosuch", env=env)
    assert down.returncode == 0, down.stderr
    said = down.stdout + down.stderr
    assert "team is down" not in said, said
    assert "no team 'nosuch'" in said and str(run_dir) in said and "nothing" in said, said
    for argv in (("status",), ("logs",), ("logs", "worker"), ("logs", "--follow"),
                 ("restart", "worker")):
        done = _team(*argv, "-p", "nosuch", env=env)
        assert done.returncode == 2, (argv, done.stdout)
        assert "no team 'nosuch'" in done.stderr and str(run_dir) in done.stderr, \
            (argv, done.stderr)
        assert "Errno" not in done.stderr, (argv, done.stderr)
    assert not run_dir.exists()  # looking created nothing


def test_a_refused_up_leaves_no_run_dir_behind(tmp_path, compose):
    # `team up README.md` (not a compose file) was refused only after it had created
    # /tmp/auvwm-<uid>/<folder>/team.lock. Every refusal must come before anything exists.
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {"TMPDIR": str(tmp)}
    inactive_end = tmp_path / "ends" / "compose.yml"
    inactive_end.parent.mkdir()
    inactive_end.write_text("x-auvwm: {exit-code-from: monitor}\nservices:\n"
                            "  a: {command: [python, -c, pass]}\n"
                            "  monitor: {command: [python, -c, pass], profiles: [never]}\n")
    attempts = [
        (str(ROOT / "README.md"),),
        (str(ROOT / "README.md"), "--detach"),
        (str(tmp_path / "missing.yml"),),
        (str(compose), "--scenario", "nosuch"),
        (str(compose), "--fail", "nobody@10"),
        (str(compose), "--fail", "nobody@10", "--detach"),
        (str(inactive_end),),
        (str(inactive_end), "--detach"),
    ]
    for argv in attempts:
        done = _team("up", *argv, env=env)
        assert done.returncode == 2, (argv, done.stdout, done.stderr)
        assert "auvwm team up:" in done.stderr, (argv, done.stderr)
        assert list(tmp.iterdir()) == [], (argv, sorted(map(str, tmp.rglob("*"))))
