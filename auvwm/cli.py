# Rule: the `auvwm` console script only dispatches. Each subcommand lives in its own
# module under auvwm.commands, exposing COMMAND (its name), HELP, add_arguments(parser)
# and run(args) -> exit code; this file discovers them, so adding one edits nothing here.
"""Command-line entry point: ``auvwm <subcommand> ...``."""

from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.metadata
import os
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


class HelpFormatter(argparse.HelpFormatter):
    """Shows an option's default once: appended as ``(default: X)`` unless the help text
    already says it, and never for required options, flags or an empty default (None,
    "", []); a tuple default is shown as the comma list the option takes."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        default = action.default
        if ("default" in text or action.required or not action.option_strings
                or default is None or default is argparse.SUPPRESS
                or isinstance(default, bool) or default in ([], "", ())):
            return text
        if isinstance(default, tuple):
            shown = ",".join(str(item) for item in default).replace("%", "%%")
            return f"{text} (default: {shown})"
        return f"{text} (default: %(default)s)"


def _use_formatter(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = HelpFormatter
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                _use_formatter(sub)


def version() -> str:
    """The installed package's version."""
    try:
        return importlib.metadata.version("auvwm")
    except importlib.metadata.PackageNotFoundError:
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser (also used by tests to check compose-file commands)."""
    parser = argparse.ArgumentParser(
        prog="auvwm",
        description="Distributed world model for AUV teams, and the archaeology mission on it.",
    )
    parser.add_argument("--version", action="version", version=f"auvwm {version()}",
                        help="print the version and exit")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for module in _command_modules():
        sub = subparsers.add_parser(module.COMMAND, help=module.HELP, description=module.HELP)
        module.add_arguments(sub)
        sub.set_defaults(_run=module.run)
    _use_formatter(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` and run the chosen subcommand; returns the process exit code.

    A user's mistake never ends in a traceback: Ctrl-C exits 130; a closed stdout
    (``auvwm team status | head -1``) exits 141 with one line on stderr; a file or
    directory the command cannot use exits 2 with one line naming it.
    """
    args = build_parser().parse_args(argv)
    try:
        code: int = args._run(args)
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        _detach_stdout()
        print(f"auvwm {args.command}: stdout was closed before the output ended",
              file=sys.stderr)
        return 141
    except OSError as exc:
        if exc.filename is None:
            raise
        print(f"auvwm {args.command}: error: cannot use {exc.filename!s}: "
              f"{exc.strerror or exc}", file=sys.stderr)
        return 2
    return code


def _detach_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush cannot fail again."""
    with contextlib.suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


if __name__ == "__main__":
    sys.exit(main())
