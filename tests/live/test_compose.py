# Rule: the compose parser is checked on small hand-written documents, one concept a test.
"""Compose parsing: interpolation, durations, services, dependencies, restart policies."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from auvwm.live.compose import (
    ComposeError,
    RestartPolicy,
    interpolate,
    parse_compose,
    parse_duration_s,
    start_order,
)


def test_interpolation_forms():
    env = {"A": "1", "EMPTY": ""}
    assert interpolate("x${A}y$A", env) == "x1y1"
    assert interpolate("${B:-d}${EMPTY:-e}${EMPTY-f}${B-g}", env) == "deg"
    assert interpolate("${A:+alt}${B:+alt}", env) == "alt"
    assert interpolate("$$A costs $$5", env) == "$A costs $5"
    assert interpolate("${B}", env) == ""
    with pytest.raises(ComposeError, match="required variable B is not set: give B"):
        interpolate("${B:?give B}", env, "services.x.command")


@pytest.mark.parametrize(("text", "seconds"), [
    ("10s", 10.0), ("1m30s", 90.0), ("500ms", 0.5), ("1h", 3600.0), (3, 3.0), ("1.5s", 1.5),
])
def test_durations(text, seconds):
    assert parse_duration_s(text, "x") == pytest.approx(seconds)


@pytest.mark.parametrize("text", ["", "10", "ten s", "5x", "1s5"])
def test_bad_durations(text):
    with pytest.raises(ComposeError, match="duration"):
        parse_duration_s(text, "x")


def _doc(**services):
    return {"services": services}


def test_service_fields(tmp_path: Path):
    doc = {
        "name": "t",
        "x-auvwm": {"exit-code-from": "b", "v": "${V:-7}"},
        "services": {
            "a": {
                "command": "python -c 'print(1)'",
                "environment": ["K=v", "E"],
                "healthcheck": {"test": ["CMD", "true"], "interval": "2s", "retries": 2,
                                "start_period": "1s", "start_interval": "200ms"},
                "restart": "on-failure:3",
                "volumes": ["data:/data", "./here:/here"],
                "secrets": ["key", {"source": "key", "target": "/etc/k"}],
            },
            "b": {"command": ["python", "-V"],
                  "depends_on": {"a": {"condition": "service_healthy"}},
                  "restart": "always", "stop_grace_period": "3s", "entrypoint": ["env"]},
        },
        "volumes": {"data": {}},
        "secrets": {"key": {"file": "./team.key"}},
    }
    project = parse_compose(doc, tmp_path, {})
    a, b = project.services["a"], project.services["b"]
    assert a.command == ("python", "-c", "print(1)")
    assert dict(a.environment) == {"K": "v", "E": ""}
    assert a.healthcheck is not None
    assert a.healthcheck.test == ("true",)
    assert a.healthcheck.interval_s == 2.0 and a.healthcheck.retries == 2
    assert a.healthcheck.start_interval_s == pytest.approx(0.2)
    assert a.restart == RestartPolicy("on-failure", 3)
    assert [(m.kind, m.source, m.target) for m in a.mounts] == [
        ("volume", "data", "/data"), ("bind", "./here", "/here"),
        ("secret", "key", "/run/secrets/key"), ("secret", "key", "/etc/k"),
    ]
    assert project.secrets["key"] == (tmp_path / "team.key").resolve()
    assert b.command == ("env", "python", "-V")
    assert b.depends_on[0].service == "a" and b.depends_on[0].condition == "service_healthy"
    assert b.stop_grace_period_s == 3.0
    assert project.extensions["x-auvwm"] == {"exit-code-from": "b", "v": "7"}
    assert start_order(project) == ["a", "b"]


def test_cmd_shell_healthcheck(tmp_path: Path):
    doc = _doc(a={"command": "x", "healthcheck": {"test": ["CMD-SHELL", "exit", "0"]}})
    check = parse_compose(doc, tmp_path, {}).services["a"].healthcheck
    assert check is not None and check.test == ("sh", "-c", "exit 0")
    doc = _doc(a={"command": "x", "healthcheck": {"test": ["NONE"]}})
    assert parse_compose(doc, tmp_path, {}).services["a"].healthcheck is None


@pytest.mark.parametrize(("policy", "code", "restarts", "expected"), [
    ("no", 1, 0, False), ("always", 0, 9, True), ("unless-stopped", 0, 0, True),
    ("on-failure", 0, 0, False), ("on-failure", 137, 0, True),
    ("on-failure:2", 1, 1, True), ("on-failure:2", 1, 2, False),
])
def test_restart_policy(tmp_path: Path, policy, code, restarts, expected):
    spec = parse_compose(_doc(a={"command": "x", "restart": policy}), tmp_path, {}).services["a"]
    assert spec.restart.should_restart(code, restarts) is expected


def test_start_order_follows_dependencies(tmp_path: Path):
    doc = _doc(
        c={"command": "x", "depends_on": ["b"]},
        b={"command": "x", "depends_on": ["a"]},
        a={"command": "x"},
        d={"command": "x"},
    )
    order = start_order(parse_compose(doc, tmp_path, {}))
    assert order.index("a") < order.index("b") < order.index("c")
    assert sorted(order) == ["a", "b", "c", "d"]


@pytest.mark.parametrize(("doc", "message"), [
    ({"services": {}}, "non-empty"),
    ([], "mapping"),
    (_doc(a={"image": "x"}), "needs a command"),
    (_doc(a={"command": "x", "depends_on": ["zz"]}), "unknown service 'zz'"),
    (_doc(a={"command": "x", "depends_on": ["b"]}, b={"command": "x", "depends_on": ["a"]}),
     "dependency cycle"),
    (_doc(a={"command": "x", "restart": "sometimes"}), "unknown restart policy"),
    (_doc(a={"command": "x", "restart": "always:3"}), "on-failure:N"),
    (_doc(a={"command": "x", "volumes": ["nope:/d"]}), "not a declared volume"),
    (_doc(a={"command": "x", "secrets": ["nope"]}), "not a declared file secret"),
    (_doc(a={"command": "x", "healthcheck": {"test": ["RUN", "x"]}}), "CMD, CMD-SHELL"),
    (_doc(a={"command": "x", "depends_on": {"b": {"condition": "later"}}}, b={"command": "x"}),
     "unknown condition"),
    (_doc(a={"command": "x", "network_mode": "service:zz"}), "network_mode: names unknown"),
    (_doc(a={"command": "x", "network_mode": "none"}), "network_mode: 'none' is not supported"),
])
def test_errors_name_the_problem(tmp_path: Path, doc, message):
    with pytest.raises(ComposeError, match=message):
        parse_compose(doc, tmp_path, {})


@pytest.mark.parametrize(("service", "key"), [
    ({"command": "x", "ports": ["8080:80"]}, "services.a.ports"),
    ({"command": "x", "user": "1000"}, "services.a.user"),
    ({"command": "x", "mem_limit": "1g"}, "services.a.mem_limit"),
    ({"command": "x", "deploy": {"replicas": 2}}, "services.a.deploy"),
    ({"command": "x", "healthcheck": {"test": ["CMD", "true"], "start_intervall": "1s"}},
     "services.a.healthcheck.start_intervall"),
    ({"command": "x", "volumes": [{"type": "tmpfs", "target": "/t"}]}, "type"),
    ({"command": "x", "volumes": [{"source": "data", "target": "/d", "read_only": True}]},
     "read_only"),
    ({"command": "x", "secrets": [{"source": "key", "mode": 256}]}, "secrets[].mode"),
])
def test_unimplemented_service_keys_are_refused_by_name(tmp_path: Path, service, key):
    doc = {"services": {"a": service}, "volumes": {"data": {}},
           "secrets": {"key": {"file": "./k"}}}
    with pytest.raises(ComposeError, match=rf"{re.escape(key)}.*not supported by the local "):
        parse_compose(doc, tmp_path, {})


@pytest.mark.parametrize(("doc", "key"), [
    ({"services": {"a": {"command": "x"}}, "configs": {"c": {"file": "./c"}}}, "configs"),
    ({"services": {"a": {"command": "x"}}, "volumes": {"d": {"external": True}}},
     "volumes.d.external"),
    ({"services": {"a": {"command": "x", "depends_on": {"b": {"restart": True}}},
                   "b": {"command": "x"}}}, "depends_on.b.restart"),
])
def test_unimplemented_top_level_and_nested_keys_are_refused(tmp_path: Path, doc, key):
    with pytest.raises(ComposeError, match=rf"{key}.*not supported"):
        parse_compose(doc, tmp_path, {})


def test_container_only_and_extension_keys_are_accepted(tmp_path: Path):
    doc = {"version": "3.9", "x-anchor": {"k": 1}, "networks": {"n": {"internal": True}},
           "services": {"a": {"command": "x", "image": "i", "build": {"context": "."},
                              "working_dir": "/app", "init": True, "x-note": "ok",
                              "networks": {"n": {"aliases": ["b"]}}}}}
    assert set(parse_compose(doc, tmp_path, {}).services) == {"a"}


def test_profiles_select_services(tmp_path: Path):
    doc = _doc(a={"command": "x"}, b={"command": "x", "profiles": ["debug"]},
               c={"command": "x", "profiles": ["never"]})
    project = parse_compose(doc, tmp_path, {})
    assert set(project.services) == {"a"} and project.inactive == ("b", "c")
    assert set(parse_compose(doc, tmp_path, {}, ("debug",)).services) == {"a", "b"}
    assert set(parse_compose(doc, tmp_path, {"COMPOSE_PROFILES": "never,debug"}).services) \
        == {"a", "b", "c"}
    assert set(parse_compose(doc, tmp_path, {}, ("*",)).services) == {"a", "b", "c"}


def test_a_profile_flag_no_service_declares_is_refused(tmp_path: Path):
    # `team up --profile dashbaord`: a typo must not start the team without what was asked
    doc = _doc(a={"command": "x"}, b={"command": "x", "profiles": ["dashboard"]})
    with pytest.raises(ComposeError, match=r"--profile dashbaord: no service .* \(profiles: "
                                           r"dashboard\)"):
        parse_compose(doc, tmp_path, {}, ("dashbaord",))
    with pytest.raises(ComposeError, match=r"\(profiles: none\)"):
        parse_compose(_doc(a={"command": "x"}), tmp_path, {}, ("debug",))
    # COMPOSE_PROFILES may be set for other projects in the same shell: tolerated
    assert set(parse_compose(doc, tmp_path, {"COMPOSE_PROFILES": "other"}).services) == {"a"}


def test_dependency_on_an_inactive_service(tmp_path: Path):
    doc = _doc(a={"command": "x", "depends_on": ["b"]}, b={"command": "x", "profiles": ["p"]})
    with pytest.raises(ComposeError, match="'b', which is in a profile that is not active"):
        parse_compose(doc, tmp_path, {})
    doc = _doc(a={"command": "x", "depends_on": {"b": {"required": False}}},
               b={"command": "x", "profiles": ["p"]})
    assert parse_compose(doc, tmp_path, {}).services["a"].depends_on == ()
    doc = _doc(a={"command": "x", "profiles": ["p"]})
    with pytest.raises(ComposeError, match="every service is in an inactive profile"):
        parse_compose(doc, tmp_path, {})


def test_env_file(tmp_path: Path):
    (tmp_path / "a.env").write_text(
        "# comment\nA=1\nexport B='raw ${X}'\nC=\"x${X}y\"\nD=${X:-d} # trailing\n\nE\n")
    (tmp_path / "b.env").write_text("A=2\n")
    doc = _doc(a={"command": "x", "env_file": ["a.env", "b.env",
                                               {"path": "gone.env", "required": False}],
                  "environment": {"C": "env wins"}})
    env = parse_compose(doc, tmp_path, {"X": "7", "E": "from env"}).services["a"].environment
    assert dict(env) == {"A": "2", "B": "raw ${X}", "C": "env wins", "D": "7", "E": "from env"}
    with pytest.raises(ComposeError, match=r"services.a.env_file: env file .*missing.env"):
        parse_compose(_doc(a={"command": "x", "env_file": "missing.env"}), tmp_path, {})
    (tmp_path / "bad.env").write_text("not a line\n")
    with pytest.raises(ComposeError, match=r"bad.env:1.*KEY=VALUE"):
        parse_compose(_doc(a={"command": "x", "env_file": "bad.env"}), tmp_path, {})


def test_standard_start_interval(tmp_path: Path):
    doc = _doc(a={"command": "x", "healthcheck": {"test": ["CMD", "true"],
                                                  "start_interval": "300ms"}})
    check = parse_compose(doc, tmp_path, {}).services["a"].healthcheck
    assert check is not None and check.start_interval_s == pytest.approx(0.3)
