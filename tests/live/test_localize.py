# Rule: the local plan is checked without starting anything: ports, paths, executables.
"""Localizing compose services: loopback endpoints, host paths, generated secrets."""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import pytest

from auvwm.live.compose import ComposeError, parse_compose
from auvwm.live.localize import localize


def _project(tmp_path: Path, services, **top):
    return parse_compose({"services": services, **top}, tmp_path, {})


def test_endpoints_become_distinct_loopback_ports(tmp_path: Path):
    project = _project(tmp_path, {
        "srv1": {"command": ["auvwm", "server", "--listen=tcp/0.0.0.0:7447"],
                 "healthcheck": {"test": ["CMD", "auvwm", "q", "--connect", "tcp/127.0.0.1:7447"]}},
        "srv2": {"command": ["auvwm", "server", "--listen", "tcp/0.0.0.0:7447"]},
        "cli": {"command": ["python", "x.py", "tcp/srv1:7447", "a=tcp/srv2:7447"]},
    })
    ports = itertools.count(20001)
    plan = localize(project, tmp_path / "run", workdir=tmp_path, alloc_port=lambda: next(ports),
                    python="/py")
    p1 = plan.ports[("srv1", 7447)]
    p2 = plan.ports[("srv2", 7447)]
    assert p1 != p2
    assert plan.services["srv1"].argv == (
        "/py", "-m", "auvwm.cli", "server", f"--listen=tcp/127.0.0.1:{p1}")
    assert plan.services["srv2"].argv[-1] == f"tcp/127.0.0.1:{p2}"
    assert plan.services["srv1"].health_argv == (
        "/py", "-m", "auvwm.cli", "q", "--connect", f"tcp/127.0.0.1:{p1}")
    assert plan.services["cli"].argv == (
        "/py", "x.py", f"tcp/127.0.0.1:{p1}", f"a=tcp/127.0.0.1:{p2}")
    assert plan.services["srv1"].listens == {7447: f"tcp/127.0.0.1:{p1}"}
    assert plan.services["cli"].env["PYTHONUNBUFFERED"] == "1"


def test_repeated_free_ports_are_not_reused(tmp_path: Path):
    project = _project(tmp_path, {
        "a": {"command": ["x", "tcp/0.0.0.0:1"]}, "b": {"command": ["x", "tcp/0.0.0.0:1"]},
    })
    answers = iter([5000, 5000, 5001])
    plan = localize(project, tmp_path / "run", workdir=tmp_path, alloc_port=lambda: next(answers))
    assert sorted(plan.ports.values()) == [5000, 5001]


def test_unknown_endpoint_host_is_an_error(tmp_path: Path):
    project = _project(tmp_path, {"a": {"command": ["x", "tcp/elsewhere:7447"]}})
    with pytest.raises(ComposeError, match="'elsewhere' is neither a service"):
        localize(project, tmp_path / "run", workdir=tmp_path)


def test_paths_map_to_run_dir_and_secrets_are_generated_once(tmp_path: Path):
    services = {"a": {
        "command": ["x", "--data-dir=/data", "/data/sub", "/database", "--key", "/run/secrets/k",
                    "--conf=/cfg/f.toml"],
        "volumes": ["d:/data", "./conf:/cfg"], "secrets": ["k"],
    }}
    project = _project(tmp_path, services, volumes={"d": {}}, secrets={"k": {"file": "k.key"}})
    run = tmp_path / "run"
    argv = localize(project, run, workdir=tmp_path, python=sys.executable).services["a"].argv
    key_path = run / "secrets" / "k"
    assert argv == ("x", f"--data-dir={run / 'volumes' / 'd'}", f"{run / 'volumes' / 'd'}/sub",
                    "/database", "--key", str(key_path), f"--conf={tmp_path / 'conf'}/f.toml")
    assert (run / "volumes" / "d").is_dir()
    key = key_path.read_text()
    assert len(bytes.fromhex(key.strip())) == 32
    localize(project, run, workdir=tmp_path)
    assert key_path.read_text() == key  # the team keeps one key across restarts
    (tmp_path / "k.key").write_text("00" * 16)
    argv = localize(project, run, workdir=tmp_path).services["a"].argv
    assert argv[5] == str((tmp_path / "k.key").resolve())


@pytest.mark.parametrize(("argv", "expected"), [
    (("/py", "-m", "auvwm.cli", "query", "--connect", "tcp/127.0.0.1:5", "--vehicle", "v",
      "stats"), ("tcp/127.0.0.1:5", "v", "auvwm")),
    (("/py", "-m", "auvwm.cli", "query", "--connect=tcp/127.0.0.1:5", "--vehicle=v",
      "--prefix=p", "stats"), ("tcp/127.0.0.1:5", "v", "p")),
    (("/py", "-m", "auvwm.cli", "query", "--connect", "tcp/127.0.0.1:5", "stats"), None),
    (("/py", "-m", "auvwm.cli", "query", "--connect", "e", "--vehicle", "v", "latest"), None),
    (("/py", "-m", "auvwm.cli", "query", "--connect", "e", "--vehicle", "v", "--x", "1",
      "stats"), None),
    (("/py", "-m", "other", "query", "--connect", "e", "--vehicle", "v", "stats"), None),
    (("sh", "-c", "exit 0"), None),
])
def test_which_health_checks_run_in_process(argv, expected):
    from auvwm.live.health import query_stats_args

    assert query_stats_args(argv) == expected


def test_process_health_checks_report_exit_codes(tmp_path: Path):
    from auvwm.live.health import run_check

    assert run_check((sys.executable, "-c", "pass"), tmp_path, {}, 10.0) is True
    assert run_check((sys.executable, "-c", "raise SystemExit(1)"), tmp_path, {}, 10.0) is False
    assert run_check(("/nonexistent/binary",), tmp_path, {}, 10.0) is False
    assert run_check((sys.executable, "-c", "import time; time.sleep(5)"), tmp_path, {},
                     0.2) is False
    # an in-process stats check against a port where nothing listens
    from auvwm.live.localize import free_port

    argv = (sys.executable, "-m", "auvwm.cli", "query", "--connect",
            f"tcp/127.0.0.1:{free_port()}", "--vehicle", "v1", "stats")
    assert run_check(argv, tmp_path, {}, 2.0) is False
