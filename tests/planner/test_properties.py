# Rule: property-based checks of the pure algorithms on random small instances.
"""Exact equals brute force; nothing beats the exact or offline optimum; allocations cover."""

from __future__ import annotations

import itertools
import random

from hypothesis import given, settings
from hypothesis import strategies as st

from planner.clustering import efficient_allocation
from planner.greedy import nn_tour_cost_m
from planner.improved import improved_plan
from planner.offline_optimum import brute_force_optimum, offline_optimum
from planner.tsp import anneal_open_path, exact_open_path, path_cost_m

coord = st.floats(min_value=-100.0, max_value=100.0, allow_nan=False, allow_infinity=False)
point = st.tuples(coord, coord)


@settings(max_examples=40, deadline=None)
@given(start=point, pts=st.lists(point, min_size=0, max_size=6), seed=st.integers(0, 99))
def test_exact_is_brute_force_and_lower_bounds_heuristics(
        start: tuple[float, float], pts: list[tuple[float, float]], seed: int) -> None:
    order, cost = exact_open_path(start, pts)
    brute = min(path_cost_m(start, pts, list(p)) for p in itertools.permutations(range(len(pts))))
    assert abs(cost - brute) <= 1e-6 * max(1.0, brute)
    assert abs(path_cost_m(start, pts, order) - cost) <= 1e-6 * max(1.0, cost)
    annealed = anneal_open_path(start, pts, random.Random(seed), iterations=200)[1]
    assert annealed >= cost - 1e-6 * max(1.0, cost)
    assert nn_tour_cost_m(start, pts) >= cost - 1e-6 * max(1.0, cost)


@settings(max_examples=25, deadline=None)
@given(starts=st.lists(point, min_size=1, max_size=3), pts=st.lists(point, min_size=1, max_size=5),
       seed=st.integers(0, 99))
def test_allocations_cover_and_never_beat_the_optimum(
        starts: list[tuple[float, float]], pts: list[tuple[float, float]], seed: int) -> None:
    optimum = offline_optimum(starts, pts).total_m
    assert abs(optimum - brute_force_optimum(starts, pts)) <= 1e-6 * max(1.0, optimum)
    vehicles = {f"vehicle/v{i}": s for i, s in enumerate(starts)}
    targets = {f"target/{i}": p for i, p in enumerate(pts)}
    km = efficient_allocation(vehicles, targets, random.Random(seed))
    assert set(km) == set(targets) and set(km.values()) <= set(vehicles)
    plan = improved_plan(vehicles, targets, random.Random(seed), makespan_weight=0.0)
    assert sorted(t for r in plan.routes.values() for t in r) == sorted(targets)
    assert plan.total_m >= optimum - 1e-6 * max(1.0, optimum)
