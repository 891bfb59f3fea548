# Rule: the Allocator's behaviour through the real LocalClient world model.
"""Tasks are created once, only capable vehicles are assigned, only changes are written."""

from __future__ import annotations

import random

import pytest

from planner.allocator import Allocator
from planner.executor import InspectionExecutor
from tests.helpers.flaky_world_model import new_world_model
from tests.planner.conftest import add_target, add_vehicle, classify, move_vehicle
from wm_client.api import WorldModel
from wm_client.model import EntityRef


def _assignee(wm: WorldModel, n: int) -> str | None:
    pv = wm.latest(f"task/{n}", "assignee")
    if pv is None:
        return None
    assert isinstance(pv.value, EntityRef)
    return pv.value.id


def _writes(wm: WorldModel, n: int) -> int:
    return len(wm.history(f"task/{n}", "assignee"))


def _team(wm: WorldModel) -> None:
    add_vehicle(wm, "sauv1", "SearchAUV", "search", (50.0, 0.0, 10.0))
    add_vehicle(wm, "iauv1", "InspectionAUV", "inspection classification", (0.0, 0.0, 10.0))
    add_vehicle(wm, "iauv2", "InspectionAUV", "inspection classification", (100.0, 0.0, 10.0))


def _blobs(wm: WorldModel) -> None:
    rng = random.Random(3)
    for n in range(6):
        cx = 0.0 if n < 3 else 100.0
        add_target(wm, n, (cx + rng.uniform(-4, 4), 50 + rng.uniform(-4, 4), 10.0))


@pytest.mark.parametrize("method", ["efficient", "greedy", "improved"])
def test_tasks_created_once_per_target(method: str) -> None:
    wm = new_world_model("sauv1")
    _team(wm)
    add_target(wm, 1, (10.0, 10.0, 10.0))
    add_target(wm, 2, (90.0, 10.0, 10.0))
    alloc = Allocator("sauv1", method, random.Random(0), replan_period_s=60.0)  # type: ignore[arg-type]
    alloc.step(0.0, wm)
    alloc.step(1.0, wm)
    tasks = {s.entity: s for s in wm.entities("Task")}
    assert set(tasks) == {"task/1", "task/2"}
    for n in (1, 2):
        state = tasks[f"task/{n}"]
        assert state.cls == "InspectionTask"
        assert state.latest["target"].value == EntityRef(f"target/{n}")
        assert len(wm.history(f"task/{n}", "type")) == 1
        assert state.latest["taskState"].value == "assigned"
    assert alloc.tasks_created == 2
    assert _assignee(wm, 1) == "vehicle/iauv1" and _assignee(wm, 2) == "vehicle/iauv2"


@pytest.mark.parametrize("method", ["efficient", "greedy", "improved"])
def test_only_capable_vehicles_are_assigned(method: str) -> None:
    wm = new_world_model("sauv1")
    # the search vehicle and a classifier-only vehicle sit on top of the targets
    add_vehicle(wm, "sauv1", "SearchAUV", "search", (50.0, 50.0, 10.0))
    add_vehicle(wm, "cauv1", "InspectionAUV", "classification", (0.0, 50.0, 10.0))
    add_vehicle(wm, "iauv1", "InspectionAUV", "inspection classification", (500.0, 0.0, 10.0))
    add_vehicle(wm, "iauv2", "InspectionAUV", "inspection", None)  # position never reported
    _blobs(wm)
    alloc = Allocator("sauv1", method, random.Random(1), replan_period_s=30.0)  # type: ignore[arg-type]
    alloc.step(0.0, wm)
    assert {_assignee(wm, n) for n in range(6)} == {"vehicle/iauv1"}


def test_no_capable_vehicle_leaves_tasks_open() -> None:
    wm = new_world_model("sauv1")
    add_vehicle(wm, "sauv1", "SearchAUV", "search", (50.0, 50.0, 10.0))
    add_target(wm, 1, (10.0, 10.0, 10.0))
    for method in ("efficient", "greedy"):
        Allocator("sauv1", method, random.Random(1), replan_period_s=30.0).step(0.0, wm)
    assert _assignee(wm, 1) is None
    state = wm.latest("task/1", "taskState")
    assert state is not None and state.value == "open"


def test_efficient_writes_only_changed_assignees_and_replans_on_period() -> None:
    wm = new_world_model("sauv1")
    _team(wm)
    _blobs(wm)
    alloc = Allocator("sauv1", "efficient", random.Random(2), replan_period_s=60.0)
    assert alloc.step(0.0, wm) == 60.0
    west = {_assignee(wm, n) for n in range(3)}
    east = {_assignee(wm, n) for n in range(3, 6)}
    assert west == {"vehicle/iauv1"} and east == {"vehicle/iauv2"}
    # a step before the period is due does not re-plan, even if vehicles moved
    move_vehicle(wm, "iauv1", (100.0, 0.0, 10.0), 10.0)
    move_vehicle(wm, "iauv2", (0.0, 0.0, 10.0), 10.0)
    assert alloc.step(30.0, wm) == 60.0
    assert all(_writes(wm, n) == 1 for n in range(6))
    # the vehicles swapped sides: every assignee changes, once
    alloc.step(60.0, wm)
    assert {_assignee(wm, n) for n in range(3)} == {"vehicle/iauv2"}
    assert all(_writes(wm, n) == 2 for n in range(6))
    # nothing changed since: a re-plan writes nothing
    alloc.step(120.0, wm)
    assert all(_writes(wm, n) == 2 for n in range(6))
    assert all(len(wm.history(f"task/{n}", "taskState")) == 2 for n in range(6))
    assert alloc.replans == 3 and alloc.assignments_written == 12


def test_efficient_replans_only_unclassified_targets() -> None:
    wm = new_world_model("sauv1")
    _team(wm)
    _blobs(wm)
    alloc = Allocator("sauv1", "efficient", random.Random(2), replan_period_s=60.0)
    alloc.step(0.0, wm)
    classify(wm, 0, "artefact", "iauv1", 30.0)
    move_vehicle(wm, "iauv1", (100.0, 0.0, 10.0), 40.0)
    move_vehicle(wm, "iauv2", (0.0, 0.0, 10.0), 40.0)
    alloc.step(60.0, wm)
    assert _writes(wm, 0) == 1 and _assignee(wm, 0) == "vehicle/iauv1"
    assert {_assignee(wm, n) for n in (1, 2)} == {"vehicle/iauv2"}


def test_greedy_assigns_each_new_target_once_to_min_increase_vehicle() -> None:
    wm = new_world_model("sauv1")
    _team(wm)
    alloc = Allocator("sauv1", "greedy", random.Random(0), replan_period_s=5.0)
    add_target(wm, 1, (40.0, 0.0, 10.0), 0.0)   # nearer iauv1 (40 vs 60)
    alloc.step(0.0, wm)
    assert _assignee(wm, 1) == "vehicle/iauv1"
    # iauv1's tour now ends at x=40; x=55 extends it by 15, iauv2's (empty) tour by 45
    add_target(wm, 2, (55.0, 0.0, 10.0), 1.0)
    assert alloc.step(1.0, wm) == 6.0
    assert _assignee(wm, 2) == "vehicle/iauv1"
    # once assigned, never re-assigned, whatever the vehicles do
    move_vehicle(wm, "iauv1", (500.0, 0.0, 10.0), 2.0)
    move_vehicle(wm, "iauv2", (45.0, 10.0, 10.0), 2.0)
    # target 3 grows iauv2's tour by 2, iauv1's (500 -> 55 -> 40 -> it) by 13
    add_target(wm, 3, (45.0, 12.0, 10.0), 3.0)
    alloc.step(3.0, wm)
    alloc.step(10.0, wm)
    assert _writes(wm, 1) == 1 and _writes(wm, 2) == 1
    assert _assignee(wm, 1) == "vehicle/iauv1"
    assert _assignee(wm, 3) == "vehicle/iauv2"
    assert alloc.assignments_written == 3


def test_constructor_checks_arguments() -> None:
    with pytest.raises(ValueError, match="method"):
        Allocator("sauv1", "random", random.Random(0), replan_period_s=1.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="replan_period_s"):
        Allocator("sauv1", "greedy", random.Random(0), replan_period_s=0.0)
    with pytest.raises(ValueError):
        Allocator("not a vehicle!", "greedy", random.Random(0), replan_period_s=1.0)
    for wait in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="takeover_after_s"):
            Allocator("sauv1", "greedy", random.Random(0), replan_period_s=1.0,
                      takeover_after_s=wait)
        with pytest.raises(ValueError, match="takeover_after_s"):
            InspectionExecutor("iauv1", "greedy", random.Random(0), takeover_after_s=wait)
