# Rule: every option of every subcommand explains itself: a help text, its default shown
# once (never "(default: None)", never on a required option), and `auvwm --version`.
"""The parser tree: help texts and defaults of every option of every subcommand."""

from __future__ import annotations

import argparse
import re
from collections.abc import Iterator

import pytest

from auvwm.cli import HelpFormatter, build_parser, main


def _parsers(parser: argparse.ArgumentParser, name: str = "auvwm"
             ) -> Iterator[tuple[str, argparse.ArgumentParser]]:
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_name, sub in action.choices.items():
                yield from _parsers(sub, f"{name} {sub_name}")


def _options() -> list[tuple[str, argparse.Action, str]]:
    out = []
    for name, parser in _parsers(build_parser()):
        formatter = parser._get_formatter()
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction | argparse._HelpAction):
                continue
            if action.help == argparse.SUPPRESS:
                continue
            shown = formatter._expand_help(action) if action.help is not None else ""
            out.append((name, action, shown))
    return out


OPTIONS = _options()


def test_the_parser_tree_is_walked_and_uses_one_formatter():
    names = {name for name, _ in _parsers(build_parser())}
    assert {"auvwm mission", "auvwm server", "auvwm team up", "auvwm query latest"} <= names
    assert all(p.formatter_class is HelpFormatter for _, p in _parsers(build_parser()))
    assert len(OPTIONS) > 100


@pytest.mark.parametrize(("command", "action", "shown"), OPTIONS,
                         ids=[f"{n}:{a.dest}" for n, a, _ in OPTIONS])
def test_every_option_has_help_and_shows_its_default_once(command, action, shown):
    assert action.help, f"{command} {action.option_strings or action.dest} has no help text"
    assert len(re.findall(r"\bdefault\b", shown)) <= 1, shown
    assert "(default: None)" not in shown and "(default: [])" not in shown, shown
    assert "(default: )" not in shown and "(default: (" not in shown, shown
    assert "==SUPPRESS==" not in shown, shown
    if action.required:
        assert "(default" not in shown, shown
    if action.option_strings and action.default not in (None, argparse.SUPPRESS, False, [],
                                                        "", ()) \
            and not isinstance(action.default, bool):
        assert "default" in shown, f"{command} {action.option_strings}: default not shown"


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert re.fullmatch(r"auvwm \d+\.\d+\.\d+\S*\n", capsys.readouterr().out)
