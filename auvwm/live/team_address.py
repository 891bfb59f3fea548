# Rule: a command printed for the user names the team the way `team status/down/logs` find
# it: `-p PROJECT` when the team uses its project's default run dir (the name alone picks
# it, whatever compose file or folder is current), else `--run-dir DIR`. A message that no
# team was found names the project and the run dir that was looked in.
"""How a printed follow-up command, or a "no such team" message, names a team."""

from __future__ import annotations

import shlex
from collections.abc import Sequence
from pathlib import Path

from auvwm.live.project import default_run_dir


def address_options(project: str | None, run_dir: Path) -> list[str]:
    """The options that make ``auvwm team ACTION`` reach the team of ``run_dir``."""
    here = run_dir.resolve()
    if project is not None and default_run_dir(project).resolve() == here:
        return ["-p", project]
    return ["--run-dir", str(here)]


def follow_up(action: str, project: str | None, run_dir: Path,
              extra: Sequence[str] = ()) -> str:
    """``auvwm team ACTION <options> EXTRA...`` as a user would type it."""
    words = ["auvwm", "team", action, *address_options(project, run_dir)]
    return " ".join([shlex.join(words), *extra])


def no_team_text(project: str | None, run_dir: Path, running: Sequence[str] = ()) -> str:
    """"no team 'NAME' in DIR", and which teams do run, if any (``running``)."""
    named = f"no team {project!r}" if project is not None else "no team"
    text = f"{named} in {run_dir} (nothing has run there)"
    others = [name for name in running if name != project]
    if others:
        text += f"; running now: {', '.join(others)} (select one with -p NAME)"
    return text
