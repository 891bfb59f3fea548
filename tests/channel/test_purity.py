# Rule: the channel model, TDMA schedule and event queue are sans-I/O; checked on their
# import statements, so adding a forbidden import fails here.
"""The sans-I/O channel modules import no I/O, clock or threading library."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FORBIDDEN = {"zenoh", "rdflib", "pyoxigraph", "socket", "time", "threading", "asyncio"}


@pytest.mark.parametrize("module", ["channel_model", "tdma", "event_queue"])
def test_module_imports_nothing_that_does_io(module: str) -> None:
    tree = ast.parse((ROOT / "channel_sim" / f"{module}.py").read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module.split(".")[0])
    assert names, "the parser found no imports at all"
    assert not names & FORBIDDEN, f"{module} imports {sorted(names & FORBIDDEN)}"
