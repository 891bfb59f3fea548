# Rule: the improved allocator's local search on instances with known better answers.
"""improved_plan: covers every target, fixes k-means' mistakes, keeps a good current plan."""

from __future__ import annotations

import math
import random

import pytest

from planner.clustering import efficient_allocation
from planner.improved import (
    DEFAULT_MAKESPAN_WEIGHT,
    improved_allocation,
    improved_plan,
    route_order,
)
from planner.tsp import exact_open_path, path_cost_m


def test_route_order_is_a_good_open_path() -> None:
    rng = random.Random(4)
    for _ in range(5):
        start = (rng.uniform(0, 100), rng.uniform(0, 100))
        pts = {f"target/{i}": (rng.uniform(0, 100), rng.uniform(0, 100)) for i in range(8)}
        order = route_order(start, pts)
        assert sorted(order) == sorted(pts)
        ids = sorted(pts)
        _, best = exact_open_path(start, [pts[i] for i in ids])
        cost = path_cost_m(start, [pts[t] for t in order], list(range(len(order))))
        assert cost <= best * 1.10


def test_plan_covers_every_target_once_and_adds_up() -> None:
    rng = random.Random(8)
    vehicles = {"vehicle/a": (0.0, 0.0), "vehicle/b": (100.0, 100.0)}
    targets = {f"target/{i}": (rng.uniform(0, 100), rng.uniform(0, 100)) for i in range(15)}
    plan = improved_plan(vehicles, targets, random.Random(1))
    visited = [t for route in plan.routes.values() for t in route]
    assert sorted(visited) == sorted(targets)
    lengths = [path_cost_m(vehicles[v], [targets[t] for t in r], list(range(len(r))))
               for v, r in plan.routes.items()]
    assert plan.total_m == pytest.approx(sum(lengths))
    assert plan.makespan_m == pytest.approx(max(lengths))
    expected = plan.total_m + DEFAULT_MAKESPAN_WEIGHT * plan.makespan_m
    assert plan.objective_m == pytest.approx(expected)


def test_fixes_kmeans_sending_a_far_vehicle() -> None:
    # Two blobs close to vehicle a; vehicle b is 1 km away. k-means gives b a blob.
    vehicles = {"vehicle/a": (0.0, 0.0), "vehicle/b": (1000.0, 0.0)}
    targets = {"target/1": (10.0, 0.0), "target/2": (11.0, 1.0),
               "target/3": (30.0, 0.0), "target/4": (31.0, 1.0)}
    kmeans = efficient_allocation(vehicles, targets, random.Random(0))
    assert set(kmeans.values()) == {"vehicle/a", "vehicle/b"}
    improved = improved_allocation(vehicles, targets, random.Random(0), makespan_weight=0.0)
    assert set(improved.values()) == {"vehicle/a"}


def test_keeps_current_assignment_when_no_better() -> None:
    vehicles = {"vehicle/a": (0.0, 0.0), "vehicle/b": (100.0, 0.0)}
    targets = {"target/1": (5.0, 0.0), "target/2": (95.0, 0.0), "target/3": (50.0, 40.0)}
    # target/3 is equidistant: either owner is optimal; the current one must be kept
    for owner in ("vehicle/a", "vehicle/b"):
        commitments = {"vehicle/a": ["target/1"], "vehicle/b": ["target/2"]}
        commitments[owner] = [*commitments[owner], "target/3"]
        alloc = improved_allocation(vehicles, targets, random.Random(3),
                                    commitments=commitments, makespan_weight=0.0)
        assert alloc["target/3"] == owner
        assert alloc["target/1"] == "vehicle/a" and alloc["target/2"] == "vehicle/b"


def test_makespan_weight_shares_the_work() -> None:
    # eight targets on a circle of radius 10 round both vehicles: one vehicle alone
    # (10 + 7 chords of 7.65 = 63.6 m) beats a split (2 * (10 + 3 * 7.65) = 65.9 m)
    vehicles = {"vehicle/a": (0.0, 0.0), "vehicle/b": (0.0, 0.0)}
    targets = {f"target/{i}": (10.0 * math.cos(i * math.pi / 4), 10.0 * math.sin(i * math.pi / 4))
               for i in range(8)}
    lazy = improved_plan(vehicles, targets, random.Random(0), makespan_weight=0.0)
    fair = improved_plan(vehicles, targets, random.Random(0), makespan_weight=2.0)
    assert min(len(r) for r in lazy.routes.values()) == 0
    assert lazy.total_m == pytest.approx(10 + 7 * 20 * math.sin(math.pi / 8))
    assert min(len(r) for r in fair.routes.values()) > 0
    assert fair.makespan_m < lazy.makespan_m
    with pytest.raises(ValueError):
        improved_plan(vehicles, targets, random.Random(0), makespan_weight=-1.0)
    with pytest.raises(ValueError):
        improved_plan({}, targets, random.Random(0))


def test_service_distance_balances_the_number_of_inspections() -> None:
    # all six targets lie just past vehicle a; b is 30 m further back. On distance
    # alone a does everything; when each inspection is worth 75 m of travel, the
    # makespan term hands b a share.
    vehicles = {"vehicle/a": (0.0, 0.0), "vehicle/b": (-30.0, 0.0)}
    targets = {f"target/{i}": (1.0 + i, 0.0) for i in range(6)}
    alone = improved_allocation(vehicles, targets, random.Random(0))
    shared = improved_allocation(vehicles, targets, random.Random(0), service_m=75.0)
    assert set(alone.values()) == {"vehicle/a"}
    counts = sorted(list(shared.values()).count(v) for v in vehicles)
    assert counts[0] >= 2
    with pytest.raises(ValueError):
        improved_plan(vehicles, targets, random.Random(0), service_m=-1.0)
