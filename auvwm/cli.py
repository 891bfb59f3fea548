# Rule: the `auvwm` console script only dispatches. Each subcommand lives in its own
# module under auvwm.commands, exposing COMMAND (its name), HELP, add_arguments(parser)
# and run(args) -> exit code; this file discovers them, so adding one edits nothing here.
"""Command-line entry point: ``auvwm <subcommand> ...``."""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence
from types import ModuleType

import auvwm.commands


def _command_modules() -> list[ModuleType]:
    modules = []
    for info in sorted(pkgutil.iter_modules(auvwm.commands.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        modules.append(importlib.import_module(f"auvwm.commands.{info.name}"))
    return modules


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser (also used by tests to check compose-file commands)."""
    parser = argparse.ArgumentParser(
        prog="auvwm",
        description="Distributed world model for AUV teams, and the archaeology mission on it.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for module in _command_modules():
        sub = subparsers.add_parser(
            module.COMMAND, help=module.HELP, description=module.HELP,
            formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        )
        module.add_arguments(sub)
        sub.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` and run the chosen subcommand; returns the process exit code."""
    args = build_parser().parse_args(argv)
    try:
        code: int = args._run(args)
    except KeyboardInterrupt:
        return 130
    return code


if __name__ == "__main__":
    sys.exit(main())
