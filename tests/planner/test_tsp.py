# Rule: the TSP orderings are checked against brute force and the exact solver.
"""Exact Held-Karp equals brute force; annealing is within 2 % of exact; helpers add up."""

from __future__ import annotations

import itertools
import math
import random

import pytest

from planner.tsp import (
    anneal_open_path,
    distance_matrix,
    exact_open_path,
    nearest_neighbour_order,
    order_targets,
    path_cost_m,
    subset_path_costs,
    tour_cost_m,
)


def _points(rng: random.Random, n: int, side_m: float = 100.0) -> list[tuple[float, ...]]:
    return [(rng.uniform(0, side_m), rng.uniform(0, side_m), rng.uniform(-5, 0))
            for _ in range(n)]


@pytest.mark.parametrize("n", [0, 1, 2, 3, 4, 5, 6, 7])
def test_exact_matches_brute_force(n: int) -> None:
    rng = random.Random(100 + n)
    for _ in range(3):
        start = _points(rng, 1)[0]
        pts = _points(rng, n)
        order, cost = exact_open_path(start, pts)
        brute = min(path_cost_m(start, pts, list(p)) for p in itertools.permutations(range(n)))
        assert sorted(order) == list(range(n))
        assert cost == pytest.approx(brute, rel=1e-12, abs=1e-9)
        assert path_cost_m(start, pts, order) == pytest.approx(cost, rel=1e-12, abs=1e-9)


def test_exact_on_a_line_visits_in_order() -> None:
    pts = [(3.0, 0.0), (1.0, 0.0), (4.0, 0.0), (2.0, 0.0)]
    order, cost = exact_open_path((0.0, 0.0), pts)
    assert order == [1, 3, 0, 2]
    assert cost == pytest.approx(4.0)


@pytest.mark.parametrize("n", [8, 9, 10, 11, 12])
def test_annealing_within_two_percent_of_exact(n: int) -> None:
    rng = random.Random(7 * n)
    gaps = []
    for instance in range(4):
        start = _points(rng, 1)[0]
        pts = _points(rng, n)
        _, exact = exact_open_path(start, pts)
        order, cost = anneal_open_path(start, pts, random.Random(instance))
        assert sorted(order) == list(range(n))
        assert cost == pytest.approx(path_cost_m(start, pts, order))
        assert cost >= exact - 1e-9
        gaps.append(cost / exact - 1)
    assert max(gaps) < 0.02


def test_annealing_improves_on_a_bad_start_and_is_seeded() -> None:
    rng = random.Random(3)
    start = (0.0, 0.0, 0.0)
    pts = _points(rng, 15)
    worst = list(range(15))
    initial_cost = path_cost_m(start, pts, worst)
    a = anneal_open_path(start, pts, random.Random(9), initial=worst)
    b = anneal_open_path(start, pts, random.Random(9), initial=worst)
    assert a == b
    assert a[1] < initial_cost


def test_order_targets_uses_exact_up_to_eight() -> None:
    rng = random.Random(11)
    start = (50.0, 50.0, 0.0)
    pts = _points(rng, 8)
    assert order_targets(start, pts, random.Random(0), iterations=0) == \
        exact_open_path(start, pts)[0]
    nine = _points(rng, 9)
    annealed = anneal_open_path(start, nine, random.Random(0), iterations=0)[0]
    assert order_targets(start, nine, random.Random(0), iterations=0) == annealed
    assert order_targets(start, nine, random.Random(0), exact_max_targets=9) == \
        exact_open_path(start, nine)[0]


def test_annealing_without_iterations_is_nearest_neighbour_then_two_opt() -> None:
    # on a line the nearest-neighbour path from the middle zig-zags; 2-opt fixes it
    pts = [(1.0, 0.0), (-2.0, 0.0), (4.5, 0.0), (-10.0, 0.0)]
    assert nearest_neighbour_order((0.0, 0.0), pts) == [0, 1, 2, 3]  # 25 m
    order, cost = anneal_open_path((0.0, 0.0), pts, random.Random(0), iterations=0)
    assert order in ([0, 2, 1, 3], [2, 0, 1, 3])  # both 19 m, the optimum
    assert cost == pytest.approx(19.0)
    assert cost == pytest.approx(exact_open_path((0.0, 0.0), pts)[1])


def test_costs_and_helpers() -> None:
    square = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    assert tour_cost_m(square, [0, 1, 2, 3], closed=True) == pytest.approx(4.0)
    assert tour_cost_m(square, [0, 1, 2, 3], closed=False) == pytest.approx(3.0)
    assert tour_cost_m(square, [0, 2, 1, 3], closed=True) == pytest.approx(2 + 2 * math.sqrt(2))
    assert path_cost_m((0.0, -1.0), square, [0, 1, 2, 3]) == pytest.approx(4.0)
    d = distance_matrix(square)
    assert d[0, 2] == pytest.approx(math.sqrt(2)) and d[2, 0] == d[0, 2]
    costs = subset_path_costs((0.0, -1.0), square)
    assert costs[0] == 0.0 and costs[0b0001] == pytest.approx(1.0)
    assert costs[0b1111] == pytest.approx(4.0)
    with pytest.raises(ValueError):
        path_cost_m((0.0, 0.0), square, [0, 1, 1, 3])
    with pytest.raises(ValueError):
        exact_open_path((0.0, 0.0), [(float(i), 0.0) for i in range(17)])
