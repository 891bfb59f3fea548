# Rule: every user mistake ends in a non-zero exit and one line on stderr, never a
# traceback. Each case is an attack a new user makes by accident: a bad path, a folder
# that cannot be written, a bad level, endpoint or value, a scenario typo, a closed pipe.
"""The CLI refuses ordinary mistakes clearly (in-process, and as real processes)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from auvwm.cli import main

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def blocker(tmp_path: Path) -> Path:
    """A plain file: any path under it cannot be created, even by root."""
    path = tmp_path / "a-file"
    path.write_text("not a folder\n")
    return path


def _code(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's own refusal
        return int(exc.code or 0)


def _fails_in_one_line(argv: list[str], capsys: pytest.CaptureFixture[str],
                       message: str) -> None:
    code = _code(argv)
    err = capsys.readouterr().err
    assert code != 0, argv
    assert "Traceback" not in err
    assert message in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert message in lines[-1], err


def _refused_with(argv: list[str], capsys: pytest.CaptureFixture[str], line: str) -> None:
    """``argv`` exits 2 with exactly ``line`` on stderr (a usage error, no traceback)."""
    code = _code(argv)
    err = capsys.readouterr().err
    assert code == 2
    assert "Traceback" not in err
    assert err.strip().splitlines() == [line]


@pytest.fixture
def no_simulation(monkeypatch: pytest.MonkeyPatch) -> None:
    """Output paths must be refused before any mission runs."""
    import mission.sim_driver

    def refuse(*_args: object, **_kwargs: object) -> None:
        raise AssertionError("the simulation ran before the bad option was found")

    monkeypatch.setattr(mission.sim_driver, "run_mission", refuse)


def test_bad_output_paths_are_refused_before_the_mission_runs(
        tmp_path: Path, blocker: Path, capsys: pytest.CaptureFixture[str],
        no_simulation: None) -> None:
    _fails_in_one_line(["mission", "--plot", str(tmp_path / "missing" / "x.png")], capsys,
                       "--plot: the folder")
    _fails_in_one_line(["mission", "--plot", str(blocker / "x.png")], capsys, "does not exist")
    _fails_in_one_line(["mission", "--plot", str(tmp_path / "x.jpg")], capsys,
                       "--plot: a plot must be a")
    _fails_in_one_line(["mission", "--log", str(blocker / "log")], capsys,
                       "--log: cannot create the folder")


@pytest.mark.parametrize(("argv", "message"), [
    (["mission", "--scenario", "{tmp}/missing.toml"], "cannot read scenario file"),
    (["mission", "--scenario", "{typo}"], "unknown key 'speeed_mps' (did you mean 'speed_mps'?)"),
    (["mission", "--scenario", "nosuch"], "no packaged scenario 'nosuch'"),
    (["experiment", "paper", "--out", "{blocker}/out"], "cannot create"),
    (["replay", "{tmp}/nolog", "--vehicle", "iauv1"], "no mission log"),
    (["replay", "{tmp}", "--vehicle", "iauv1", "--data-dir", "{blocker}/store"],
     "--data-dir: cannot open a store"),
    (["ontology", "--out", "{blocker}/x.ttl"], "auvwm ontology: error: cannot write"),
    (["team", "up", "--run-dir", "{blocker}/run"], "Not a directory"),
    (["team", "up", "--run-dir", "{tmp}/run", "--scenario", "{typo}"], "did you mean"),
    (["team", "status", "--run-dir", "{tmp}/none"], "no team state"),
    (["proxy", "--log-level", "LOUD"], "argument --log-level: invalid choice: 'loud'"),
    (["server", "--vehicle", "s", "--data-dir", "{tmp}/d", "--listen", "tcp/127.0.0.1:9",
      "--log-level", "LOUD"], "argument --log-level: invalid choice"),
    (["server", "--vehicle", "s", "--data-dir", "{tmp}/d", "--listen", "nowhere"],
     "argument --listen: endpoint 'nowhere' is not of the form"),
    (["query", "--connect", "nowhere", "--vehicle", "sauv1", "stats"],
     "argument --connect: endpoint 'nowhere'"),
    (["query", "--connect", "tcp/127.0.0.1:9", "--vehicle", "bad id", "stats"],
     "argument --vehicle: vehicle id 'bad id'"),
    (["vehicle", "--vehicle", "iauv1", "--role", "inspection", "--connect", "nowhere"],
     "argument --connect"),
    (["monitor", "--island", "sauv1=nowhere"], "endpoint 'nowhere' is not of the form"),
    (["proxy", "--island", "a=tcp/127.0.0.1:1", "--island", "b=nowhere"], "nowhere"),
    (["proxy", "--config", "{tmp}/missing.toml"], "cannot read config"),
    (["team", "up", "--time-scale", "0"], "argument --time-scale: must be > 0"),
    (["team", "up", "--packet-error-rate", "1.5"], "packet_error_rate must be in [0, 1]"),
    (["mission", "--packet-error-rate", "-0.1"], "packet_error_rate must be in [0, 1]"),
    (["vehicle", "--vehicle", "iauv1", "--role", "inspection", "--connect",
      "tcp/127.0.0.1:9", "--seed", "-1"], "argument --seed: must be >= 0"),
    (["allocator", "--vehicle", "sauv1", "--connect", "tcp/127.0.0.1:9", "--time-scale",
      "nan"], "argument --time-scale: expected a finite number"),
    # a credentials file that is not there: refused with the options, before any session
    (["allocator", "--vehicle", "sauv1", "--connect", "tcp/127.0.0.1:9", "--credentials",
      "{tmp}/missing.credentials"], "cannot read credentials file"),
    (["vehicle", "--vehicle", "iauv1", "--role", "inspection", "--connect", "tcp/127.0.0.1:9",
      "--credentials", "{tmp}/missing.credentials"], "cannot read credentials file"),
])
def test_mistakes_exit_non_zero_with_one_line(argv, message, tmp_path: Path, blocker: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    typo = tmp_path / "typo.toml"
    typo.write_text("[search]\nspeeed_mps = 2.0\n")
    argv = [a.format(tmp=tmp_path, blocker=blocker, typo=typo) for a in argv]
    _fails_in_one_line(argv, capsys, message)


def test_query_with_a_missing_credentials_file_is_a_bad_option_not_a_refusal(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # A typo in the file name is the user's own mistake: exit 2 with one line, not the
    # server's `bad_request` JSON and exit 1 (which means the server refused a request).
    code = _code(["query", "--connect", "tcp/127.0.0.1:9", "--vehicle", "iauv1",
                  "--credentials", str(tmp_path / "observr.credentials"), "stats"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("auvwm query: error: cannot read credentials file"), err
    assert "bad_request" not in err


def _run_closed_stdout(args: list[str]) -> subprocess.CompletedProcess[str]:
    """Run ``auvwm ARGS`` with its stdout already closed by the reader (like `| head`)."""
    proc = subprocess.Popen([sys.executable, "-m", "auvwm.cli", *args], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()
    err = proc.stderr.read()
    return subprocess.CompletedProcess(args, proc.wait(60), "", err)


def test_a_closed_pipe_exits_141_with_one_line(tmp_path: Path) -> None:
    (tmp_path / "team.json").write_text(json.dumps({
        "launcher_pid": 0, "servers": {},
        "services": {f"svc{i}": {"state": "exited", "pid": None} for i in range(50)}}))
    done = _run_closed_stdout(["team", "status", "--run-dir", str(tmp_path)])
    assert done.returncode == 141, done.stderr
    assert "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines() == [
        "auvwm team: stdout was closed before the output ended"]


def test_an_unusable_path_in_a_real_process_has_no_traceback(blocker: Path) -> None:
    done = subprocess.run([sys.executable, "-m", "auvwm.cli", "team", "up", "--run-dir",
                           str(blocker / "run")], cwd=REPO, capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines() == [
        f"auvwm team: error: cannot use {blocker / 'run'}: Not a directory"]


@pytest.fixture(scope="module")
def mission_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real two-target mission log (what `auvwm mission --log` writes)."""
    log = tmp_path_factory.mktemp("log") / "log"
    assert main(["mission", "--targets", "2", "--json", "--log", str(log)]) == 0
    return log


def _listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def test_replay_refuses_a_data_dir_that_is_not_empty_before_writing_anything(
        mission_log: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # the new user's mistake: the log directory itself as the "(new) directory"
    capsys.readouterr()
    before = _listing(mission_log)
    _refused_with(["replay", str(mission_log), "--vehicle", "iauv1", "--data-dir",
                   str(mission_log)], capsys,
                  f"auvwm replay: error: --data-dir: {str(mission_log)!r} is not empty "
                  "(give a new or empty directory)")
    assert _listing(mission_log) == before  # no rdf/ or wal/ written into the log


def test_replay_refuses_a_data_dir_that_is_a_file(
        mission_log: Path, blocker: Path, capsys: pytest.CaptureFixture[str]) -> None:
    capsys.readouterr()
    _fails_in_one_line(["replay", str(mission_log), "--vehicle", "iauv1", "--data-dir",
                        str(blocker)], capsys,
                       f"--data-dir: {str(blocker)!r} is not a directory")
    assert blocker.read_text() == "not a folder\n"


@pytest.mark.parametrize("make", [False, True], ids=["missing", "empty"])
def test_replay_accepts_a_missing_or_empty_data_dir(
        mission_log: Path, tmp_path: Path, make: bool,
        capsys: pytest.CaptureFixture[str]) -> None:
    store = tmp_path / "store"
    if make:
        store.mkdir()
    assert main(["replay", str(mission_log), "--vehicle", "iauv1", "--json",
                 "--data-dir", str(store)]) == 0
    assert json.loads(capsys.readouterr().out)["values"] > 0
    assert any(store.iterdir())  # the durable store went there


def _old_log(folder: Path) -> dict[str, str]:
    """An earlier mission's log in ``folder`` (a live one: one values file per vehicle)."""
    folder.mkdir()
    files = {"mission.json": '{"scenario": "paper", "seed": 99}\n',
             "values-iauv1.jsonl": "earlier mission\n"}
    for name, text in files.items():
        (folder / name).write_text(text)
    return files


def test_mission_refuses_a_log_dir_that_holds_a_log_before_the_mission_runs(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], no_simulation: None) -> None:
    log = tmp_path / "run1"
    files = _old_log(log)
    _refused_with(["mission", "--targets", "2", "--log", str(log)], capsys,
                  f"auvwm mission: error: --log: {str(log)!r} is not empty (pass --force to "
                  "overwrite it)")
    assert {p.name: p.read_text() for p in log.iterdir()} == files  # left as it was


def test_mission_log_force_replaces_the_earlier_log(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "run1"
    _old_log(log)
    assert main(["mission", "--targets", "2", "--seed", "3", "--json", "--log", str(log),
                 "--force"]) == 0
    capsys.readouterr()
    # the whole earlier log is gone: replay must not mix its values with the new ones
    assert sorted(p.name for p in log.iterdir()) == ["mission.json", "values.jsonl"]
    assert json.loads((log / "mission.json").read_text())["seed"] == 3


def test_mission_log_may_be_an_empty_existing_dir(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "empty"
    log.mkdir()
    assert main(["mission", "--targets", "2", "--json", "--log", str(log)]) == 0
    capsys.readouterr()
    assert (log / "values.jsonl").stat().st_size > 0


_ISLANDS = ["--island", "sauv1=tcp/127.0.0.1:9", "--island", "iauv1=tcp/127.0.0.1:9",
            "--island", "iauv2=tcp/127.0.0.1:9"]
_TARGET_OPTIONS = [
    (["mission"], "--targets"),
    (["team", "up"], "--targets"),
    (["vehicle", "--vehicle", "iauv1", "--role", "inspection", "--connect",
      "tcp/127.0.0.1:9"], "--targets"),
    (["monitor", *_ISLANDS], "--targets"),
    (["experiment", "paper"], "--targets1"),
    (["experiment", "paper"], "--targets2"),
    (["experiment", "faults"], "--targets1"),
]


@pytest.mark.parametrize(("argv", "option"), _TARGET_OPTIONS)
def test_a_huge_target_count_is_refused_by_the_option_parser(
        argv: list[str], option: str, capsys: pytest.CaptureFixture[str]) -> None:
    # `auvwm mission --targets 100000` ran past 60 s with no output. Parsed only, so that
    # the code without the bound cannot start a huge mission, team or experiment here.
    from auvwm.cli import build_parser
    from wm_server.arg_types import MAX_TARGETS

    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args([*argv, option, "100000"])
    err = capsys.readouterr().err
    assert exc.value.code == 2
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1].endswith(
        f"error: argument {option}: must be at most {MAX_TARGETS} (a bigger mission takes "
        "minutes to simulate), got 100000")


def test_mission_with_a_huge_target_count_exits_2_before_it_runs(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], no_simulation: None) -> None:
    log = tmp_path / "log"
    assert _code(["mission", "--targets", "100000", "--log", str(log)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert "argument --targets: must be at most" in err.strip().splitlines()[-1]
    assert not log.exists()


@pytest.mark.parametrize(("argv", "option"), _TARGET_OPTIONS)
def test_the_largest_target_count_is_accepted(argv: list[str], option: str) -> None:
    from auvwm.cli import build_parser
    from wm_server.arg_types import MAX_TARGETS

    args = build_parser().parse_args([*argv, option, str(MAX_TARGETS)])
    assert getattr(args, option.lstrip("-")) == MAX_TARGETS


def test_the_readme_states_the_target_bound() -> None:
    from wm_server.arg_types import MAX_TARGETS

    readme = (REPO / "README.md").read_text(encoding="utf-8")
    assert f"`--targets` takes 1 to {MAX_TARGETS} " in readme
