# Rule: `auvwm server` only parses arguments and hands them to wm_server.daemon.
"""``auvwm server``: run one vehicle's world-model daemon over Zenoh."""

from __future__ import annotations

import argparse

from wm_server.daemon import add_server_arguments, link_driver_module, run_server

COMMAND = "server"
HELP = "Run a vehicle's world-model server (store + Zenoh queryables + change notifications)."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Server options, plus the live link's options when the link driver is installed."""
    add_server_arguments(parser)
    module = link_driver_module()
    add_link = getattr(module, "add_link_arguments", None) if module is not None else None
    if add_link is not None:
        add_link(parser)


def run(args: argparse.Namespace) -> int:
    """Serve until SIGINT/SIGTERM."""
    return run_server(args)
