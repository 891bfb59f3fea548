# Rule: the README says every benchmark runs as `.venv/bin/python benchmarks/<name>.py
# --help`; run that way, only the script's own folder is on sys.path, so a benchmark that
# imports the test helpers must put the repository root there first.
"""Every benchmark script that imports ``tests`` can be run as a plain script."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
SCRIPTS = sorted(BENCHMARKS.glob("*.py"))


def _first_tests_import(tree: ast.Module) -> int | None:
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "tests":
            return node.lineno
        if isinstance(node, ast.Import) and any(a.name.split(".")[0] == "tests"
                                                for a in node.names):
            return node.lineno
    return None


def _puts_the_root_on_sys_path_before(tree: ast.Module, lineno: int) -> bool:
    return any("sys.path" in ast.unparse(node) and node.lineno < lineno
               for node in tree.body if not isinstance(node, ast.Import | ast.ImportFrom))


def test_the_benchmarks_folder_is_found():
    assert len(SCRIPTS) > 10


@pytest.mark.parametrize("script", SCRIPTS, ids=[s.stem for s in SCRIPTS])
def test_a_benchmark_importing_tests_runs_as_a_script(script: Path):
    tree = ast.parse(script.read_text(encoding="utf-8"))
    lineno = _first_tests_import(tree)
    if lineno is None:
        return
    assert _puts_the_root_on_sys_path_before(tree, lineno), (
        f"{script.name} imports tests at line {lineno} without putting the repository root "
        f"on sys.path first: `python benchmarks/{script.name} --help` fails")
