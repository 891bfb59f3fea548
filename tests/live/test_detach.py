# Rule: `team up --detach` is checked in-process with a stand-in launcher: what the user
# sees when they press Ctrl-C while it waits for the team to start.
"""``auvwm.live.detach``: Ctrl-C while waiting for a detached team."""

from __future__ import annotations

import argparse
import subprocess
from pathlib import Path

import pytest

import auvwm.live.detach as detach_module


class _StillStarting:
    """A background launcher that has not finished starting the team."""

    pid = 4242

    def __init__(self, *_args: object, **_kwargs: object) -> None:
        pass

    def poll(self) -> None:
        return None


def test_ctrl_c_while_waiting_says_the_team_keeps_starting_and_how_to_stop_it(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    # The user presses Ctrl-C during `team up --detach`: the launcher runs in its own
    # session and carries on, so saying nothing (exit 130) left a team they thought
    # they had cancelled.
    def ctrl_c(_path: Path) -> dict[str, object]:
        raise KeyboardInterrupt

    monkeypatch.setattr(subprocess, "Popen", _StillStarting)
    monkeypatch.setattr(detach_module, "read_state", ctrl_c)
    args = argparse.Namespace(wait_timeout_s=60.0, log=None, scenario=None)
    run_dir = tmp_path / "run"
    try:
        code = detach_module.detach(args, tmp_path / "compose.yml", run_dir, project="t2")
    except KeyboardInterrupt:
        pytest.fail("Ctrl-C escaped `team up --detach` without a word about the team")
    err = capsys.readouterr().err
    assert code == 130
    assert "keeps starting in the background (launcher pid 4242)" in err, err
    assert f"auvwm team down --run-dir {run_dir}" in err, err
