# Rule: the supervisor is exercised with trivial `python -c` services on this machine;
# every wait is a condition with a deadline, never a fixed sleep.
"""The local process supervisor: order, health, restarts, prefixed logs, shutdown."""

from __future__ import annotations

import contextlib
import io
import json
import os
import threading
import time
from pathlib import Path

import pytest

from auvwm.live.compose import parse_compose
from auvwm.live.localize import localize
from auvwm.live.supervisor import Supervisor
from tests.helpers.waiting import wait_for

pytestmark = pytest.mark.live


def _supervisor(tmp_path: Path, services, exit_code_from=None, **kwargs):
    project = parse_compose({"services": services}, tmp_path, {})
    plan = localize(project, tmp_path / "run", workdir=tmp_path)
    out = io.StringIO()
    sup = Supervisor(plan, out=out, exit_code_from=exit_code_from,
                     state_path=tmp_path / "state.json", **kwargs)
    return sup, out




def _py(code: str) -> list[str]:
    return ["python", "-c", code]


def test_healthy_dependency_starts_first_and_logs_are_prefixed(tmp_path: Path):
    services = {
        "db": {
            "command": _py("import time, pathlib; time.sleep(0.3); "
                           "pathlib.Path('ready').write_text('1'); print('db up'); time.sleep(60)"),
            "healthcheck": {"test": ["CMD", "python", "-c",
                                     "import os, sys; sys.exit(not os.path.exists('ready'))"],
                            "interval": "1s", "start_interval": "100ms", "retries": 50},
        },
        "app": {
            "command": _py("import os, sys; print('db ready:', os.path.exists('ready'));"
                           " sys.exit(4)"),
            "depends_on": {"db": {"condition": "service_healthy"}},
        },
    }
    sup, out = _supervisor(tmp_path, services, exit_code_from="app")
    assert sup.run() == 4
    text = out.getvalue()
    assert "app  | db ready: True" in text
    assert "db   | db up" in text
    assert '"event": "service_health", "service": "db", "health": "healthy"' in text
    state = json.loads((tmp_path / "state.json").read_text())
    assert state["services"]["db"]["state"] == "stopped"
    assert state["services"]["app"]["exit_code"] == 4


def test_restart_on_failure_until_success(tmp_path: Path):
    crash_twice = _py(
        "import pathlib, sys; p = pathlib.Path('runs');"
        " n = int(p.read_text()) if p.exists() else 0;"
        " p.write_text(str(n + 1)); print('run', n); sys.exit(0 if n >= 2 else 3)"
    )
    sup, out = _supervisor(tmp_path, {"job": {"command": crash_twice, "restart": "on-failure"}},
                           exit_code_from="job", restart_backoff_s=0.05)
    assert sup.run() == 0
    assert (tmp_path / "runs").read_text() == "3"
    assert out.getvalue().count('"event": "service_exited", "service": "job", "code": 3') == 2


def test_max_retries_and_no_restart(tmp_path: Path):
    sup, out = _supervisor(tmp_path, {
        "flaky": {"command": _py("import sys; sys.exit(5)"), "restart": "on-failure:1"},
        "once": {"command": _py("print('hi')")},
    }, restart_backoff_s=0.05)
    assert sup.run() == 1  # everything exited, not all with 0
    assert out.getvalue().count('"event": "service_exited", "service": "flaky", "code": 5') == 2


def test_all_succeeding_without_exit_code_from(tmp_path: Path):
    sup, _ = _supervisor(tmp_path, {"a": {"command": _py("pass")}, "b": {"command": _py("pass")}})
    assert sup.run() == 0


def test_unhealthy_dependency_fails_the_team(tmp_path: Path):
    sup, out = _supervisor(tmp_path, {
        "db": {"command": _py("import time; time.sleep(60)"),
               "healthcheck": {"test": ["CMD", "python", "-c", "raise SystemExit(1)"],
                               "start_interval": "50ms", "retries": 2}},
        "app": {"command": _py("pass"), "depends_on": {"db": {"condition": "service_healthy"}}},
    })
    assert sup.run() == 1
    assert "dependency db of app is unhealthy" in out.getvalue()


def test_stop_terminates_everything_and_kills_stubborn_children(tmp_path: Path):
    stubborn = _py("import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN);"
                   " print('ready', flush=True); time.sleep(60)")
    sup, out = _supervisor(tmp_path, {
        "polite": {"command": _py("import time; print('ready', flush=True); time.sleep(60)")},
        "stubborn": {"command": stubborn, "stop_grace_period": "500ms",
                     "depends_on": ["polite"]},
    })
    result: list[int] = []
    thread = threading.Thread(target=lambda: result.append(sup.run()))
    started = time.monotonic()
    thread.start()
    assert wait_for(lambda: out.getvalue().count("| ready") == 2, 20.0, "two ready lines")
    state = json.loads((tmp_path / "state.json").read_text())
    pids = [s["pid"] for s in state["services"].values()]
    sup.request_stop("test over")
    thread.join(timeout=20)
    assert result == [130]
    assert time.monotonic() - started < 15
    text = out.getvalue()
    assert '"event": "service_killed", "service": "stubborn"' in text
    # dependents stop before what they depend on
    assert (text.index('"event": "service_stopping", "service": "stubborn"')
            < text.index('"event": "service_stopping", "service": "polite"'))
    for pid in pids:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def test_crashed_service_is_restarted_with_a_new_pid(tmp_path: Path):
    sup, out = _supervisor(tmp_path, {
        "srv": {"command": _py("import time; print('up', flush=True); time.sleep(60)"),
                "restart": "always"},
    }, restart_backoff_s=0.05)
    thread = threading.Thread(target=sup.run)
    thread.start()
    state_path = tmp_path / "state.json"

    def pid():
        if not state_path.exists():
            return None
        return json.loads(state_path.read_text())["services"]["srv"]["pid"]

    try:
        assert wait_for(lambda: pid() is not None and "up" in out.getvalue(), 20.0, "srv up")
        first = pid()
        os.kill(first, 9)
        assert wait_for(lambda: pid() not in (None, first), 20.0, "srv restarted")
        assert json.loads(state_path.read_text())["services"]["srv"]["restarts"] == 1
        assert '"event": "service_exited", "service": "srv", "code": -9' in out.getvalue()
    finally:
        sup.request_stop()
        thread.join(timeout=20)


# Runs the rest of argv with SIGHUP at its default, as in a terminal: the suite itself may
# run under nohup (SIGHUP ignored, inherited across exec), and a launcher that finds SIGHUP
# ignored rightly keeps ignoring it.
_HANGUP_AS_IN_A_TERMINAL = ("import os, signal, sys; signal.signal(signal.SIGHUP, "
                            "signal.SIG_DFL); os.execv(sys.executable, [sys.executable, "
                            "*sys.argv[1:]])")


def _launch(tmp_path: Path, compose, *, hangup_as_in_a_terminal: bool = False):
    import subprocess
    import sys

    import yaml

    path = tmp_path / "compose.yml"
    path.write_text(yaml.safe_dump(compose))
    log = (tmp_path / "launcher.log").open("wb")
    prefix = ["-c", _HANGUP_AS_IN_A_TERMINAL] if hangup_as_in_a_terminal else []
    proc = subprocess.Popen(
        [sys.executable, *prefix, "-m", "auvwm.cli", "team", "up", str(path), "--no-color",
         "--run-dir", str(tmp_path / "run")],
        stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    return proc, tmp_path / "launcher.log"


def _pids_once_both_ready(tmp_path: Path, log: Path) -> list[int]:
    assert wait_for(lambda: log.read_text().count("| ready") == 2, 30.0, "two ready lines")
    state = json.loads((tmp_path / "run" / "team.json").read_text())
    return [int(s["pid"]) for s in state["services"].values()]


def _assert_gone(pids: list[int]) -> None:
    for pid in pids:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def test_team_up_stops_on_sigterm_and_a_second_signal_kills_at_once(tmp_path: Path):
    import signal

    stubborn = _py("import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN);"
                   " print('ready', flush=True); time.sleep(120)")
    proc, log = _launch(tmp_path, {"services": {
        "a": {"command": stubborn, "stop_grace_period": "60s"},
        "b": {"command": stubborn, "stop_grace_period": "60s"},
    }})
    try:
        pids = _pids_once_both_ready(tmp_path, log)
        started = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        assert wait_for(lambda: '"service_stopping", "service": "a"' in log.read_text(), 10.0,
                        "service a stopping")
        proc.send_signal(signal.SIGTERM)  # impatient: do not wait 60 s
        assert proc.wait(timeout=20) == 130
        assert time.monotonic() - started < 15
        _assert_gone(pids)
    finally:
        if proc.poll() is None:
            proc.kill()


def test_closing_the_terminal_of_team_up_stops_the_team_instead_of_orphaning_it(
        tmp_path: Path):
    # The user closes the terminal a foreground `team up` runs in: the launcher gets
    # SIGHUP. It used to die at once and leave every service running.
    import signal

    sleeper = _py("print('ready', flush=True); import time; time.sleep(120)")
    proc, log = _launch(tmp_path, {"services": {"a": {"command": sleeper},
                                                "b": {"command": sleeper}}},
                        hangup_as_in_a_terminal=True)
    pids: list[int] = []
    try:
        pids = _pids_once_both_ready(tmp_path, log)
        proc.send_signal(signal.SIGHUP)
        assert proc.wait(timeout=30) == 130
        _assert_gone(pids)
    finally:
        if proc.poll() is None:
            proc.kill()
        for pid in pids:  # a failing run must not leave the sleepers behind
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)


def test_team_up_returns_the_exit_code_of_the_chosen_service(tmp_path: Path):
    proc, log = _launch(tmp_path, {
        "x-auvwm": {"exit-code-from": "job"},
        "services": {
            "job": {"command": _py("import sys; print('working'); sys.exit(7)"),
                    "depends_on": {"infra": {"condition": "service_started"}}},
            "infra": {"command": _py("import time; time.sleep(120)")},
        }})
    try:
        assert proc.wait(timeout=30) == 7
    finally:
        if proc.poll() is None:
            proc.kill()
    text = log.read_text()
    assert "job   | working" in text and '"service_stopped", "service": "infra"' in text
