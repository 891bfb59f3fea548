# Rule: role interests carry what the mission needs and no more; planner modules stay pure.
"""interests_for_role, and that no planner module does I/O or reads the wall clock."""

from __future__ import annotations

import ast
import json
import pathlib
import subprocess
import sys

import pytest

from planner.roles import interests_for_role
from wm_client.interest import matches_any

PLANNER = pathlib.Path(__file__).resolve().parents[2] / "planner"
FORBIDDEN = ("zenoh", "rdflib", "pyoxigraph", "socket", "time", "threading", "asyncio")

# (entity, class, property) -> wanted by the leader / by an inspection vehicle
CASES = [
    ("vehicle/iauv1", "InspectionAUV", "type", True, True),
    ("vehicle/iauv1", "InspectionAUV", "capabilities", True, True),
    ("vehicle/iauv1", "InspectionAUV", "position", True, False),
    ("vehicle/iauv1", "InspectionAUV", "status", False, False),
    ("vehicle/iauv1", "InspectionAUV", "distanceTravelled_m", False, False),
    ("target/3", "Target", "targetPosition", False, True),
    ("target/3", "Target", "type", False, True),
    ("target/3", "Target", "classification", True, True),
    ("target/3", "Target", "detectedBy", False, False),
    ("task/3", "InspectionTask", "type", False, True),
    ("task/3", "InspectionTask", "target", False, True),
    ("task/3", "InspectionTask", "assignee", False, True),
    ("task/3", "InspectionTask", "taskState", True, False),
]


@pytest.mark.parametrize(("entity", "cls", "prop", "leader", "inspection"), CASES)
def test_role_interests(entity: str, cls: str, prop: str, leader: bool, inspection: bool) -> None:
    assert matches_any(interests_for_role("leader"), entity, cls, prop) is leader
    assert matches_any(interests_for_role("inspection"), entity, cls, prop) is inspection


def test_unknown_role_is_refused() -> None:
    with pytest.raises(ValueError, match="role"):
        interests_for_role("search")


def test_planner_imports_no_io_modules() -> None:
    """Import every planner module in a fresh interpreter and list what it loaded.

    scipy loads socket and threading for its own worker pools, so the numeric
    libraries are imported first as the baseline: the planner itself must add none of
    the forbidden modules (nor scikit-learn, which would load asyncio), and zenoh and
    the RDF libraries must never load.
    """
    modules = sorted(p.stem for p in PLANNER.glob("*.py") if p.stem != "__init__")
    code = (
        "import sys, json\n"
        "import numpy, scipy.optimize, elkai\n"
        "before = set(sys.modules)\n"
        f"for m in {modules!r}: __import__('planner.' + m)\n"
        "print(json.dumps({'added': sorted(set(sys.modules) - before),\n"
        "                  'all': sorted(sys.modules)}))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=PLANNER.parent)
    loaded = json.loads(out.stdout)
    assert "planner.executor" in loaded["added"]
    assert [m for m in loaded["added"] if m.split(".")[0] in (*FORBIDDEN, "sklearn")] == []
    never = ("zenoh", "rdflib", "pyoxigraph")
    assert [m for m in loaded["all"] if m.split(".")[0] in never] == []


@pytest.mark.parametrize("path", sorted(PLANNER.glob("*.py")), ids=lambda p: p.name)
def test_planner_source_has_no_io_imports_or_clock_calls(path: pathlib.Path) -> None:
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [node.module or ""]
        else:
            names = []
        for name in names:
            assert name.split(".")[0] not in (*FORBIDDEN, "datetime", "os", "subprocess"), \
                f"{path.name} imports {name}"
        if isinstance(node, ast.Attribute):
            assert node.attr not in ("perf_counter", "monotonic", "sleep", "now", "utcnow"), \
                f"{path.name} uses .{node.attr}"
