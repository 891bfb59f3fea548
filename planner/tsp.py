# Rule: pure travelling-salesman ordering. Exact (Held-Karp dynamic programming) for few
# targets, seeded simulated annealing with 2-opt moves for more; no I/O, no clock, the
# random generator is handed in.
"""Open-path TSP: the order in which one vehicle visits its targets from where it is.

The paper (section V.A) solves the ordering exactly when a vehicle has at most eight
targets and by simulated annealing otherwise. "Exact" here is Held-Karp dynamic
programming, which returns the same optimum as enumerating every permutation at a
fraction of the cost. Distances are Euclidean over every coordinate given (east, north,
depth in metres).
"""

from __future__ import annotations

import itertools
import math
import random
from collections.abc import Sequence
from typing import TypeAlias

import numpy as np
import numpy.typing as npt

Point: TypeAlias = tuple[float, ...]
FloatArray: TypeAlias = npt.NDArray[np.float64]

EXACT_MAX_TARGETS = 8
"""The paper's threshold: at most this many targets are ordered exactly."""
HELD_KARP_MAX_TARGETS = 16
"""The largest instance the exact solver accepts (its table has 2^n * n cells)."""
DEFAULT_SA_ITERATIONS = 10_000
_T_START_FRAC = 0.3  # start temperature, as a fraction of the initial mean edge
_T_END_FRAC = 0.03  # end temperature, likewise


def distance_m(a: Sequence[float], b: Sequence[float]) -> float:
    """Euclidean distance between two points of the same dimension."""
    if len(a) != len(b):
        raise ValueError(f"points of different dimension: {len(a)} and {len(b)}")
    return math.dist(a, b)


def distance_matrix(points: Sequence[Sequence[float]]) -> FloatArray:
    """The symmetric matrix of pairwise Euclidean distances."""
    arr = _as_array(points)
    diff = arr[:, None, :] - arr[None, :, :]
    out: FloatArray = np.sqrt((diff * diff).sum(axis=2))
    return out


def path_cost_m(start: Sequence[float], points: Sequence[Sequence[float]],
                order: Sequence[int]) -> float:
    """Length of the open path from ``start`` through ``points`` in ``order``."""
    _check_order(order, len(points))
    total = 0.0
    here: Sequence[float] = start
    for index in order:
        total += distance_m(here, points[index])
        here = points[index]
    return total


def tour_cost_m(points: Sequence[Sequence[float]], order: Sequence[int], *,
                closed: bool) -> float:
    """Length of visiting ``points`` in ``order``; ``closed`` adds the return leg."""
    _check_order(order, len(points))
    if not order:
        return 0.0
    total = sum(distance_m(points[a], points[b]) for a, b in itertools.pairwise(order))
    if closed and len(order) > 1:
        total += distance_m(points[order[-1]], points[order[0]])
    return total


def exact_open_path(start: Sequence[float],
                    points: Sequence[Sequence[float]]) -> tuple[list[int], float]:
    """The optimal open path from ``start`` visiting every point (Held-Karp).

    Returns the visiting order (indices into ``points``) and its length in metres.
    Accepts at most ``HELD_KARP_MAX_TARGETS`` points.
    """
    n = len(points)
    if n > HELD_KARP_MAX_TARGETS:
        raise ValueError(f"exact ordering accepts at most {HELD_KARP_MAX_TARGETS} points, got {n}")
    if n == 0:
        return [], 0.0
    table, parent, _ = held_karp_tables(start, points)
    full = (1 << n) - 1
    last = int(np.argmin(table[full]))
    cost = float(table[full, last])
    order = _reconstruct(parent, full, last)
    return order, cost


def held_karp_tables(start: Sequence[float], points: Sequence[Sequence[float]]
                     ) -> tuple[FloatArray, npt.NDArray[np.int64], FloatArray]:
    """Held-Karp tables for open paths from ``start``.

    ``table[mask, j]`` is the length of the shortest path from ``start`` that visits
    exactly the points in ``mask`` (a bit set) and ends at point ``j`` (infinity when
    ``j`` is not in ``mask``); ``parent[mask, j]`` is the point before ``j`` on it (-1 for
    the first). The third value is the distance matrix with ``start`` as row/column 0.
    """
    n = len(points)
    if n > HELD_KARP_MAX_TARGETS:
        raise ValueError(f"exact ordering accepts at most {HELD_KARP_MAX_TARGETS} points, got {n}")
    dist = distance_matrix([tuple(start), *[tuple(p) for p in points]])
    d_pts = dist[1:, 1:]
    size = 1 << n
    table: FloatArray = np.full((size, max(n, 1)), np.inf)
    parent: npt.NDArray[np.int64] = np.full((size, max(n, 1)), -1, dtype=np.int64)
    if n == 0:
        return table, parent, dist
    masks = np.arange(size, dtype=np.int64)
    popcount = np.zeros(size, dtype=np.int64)
    for bit in range(n):
        popcount += (masks >> bit) & 1
    for j in range(n):
        table[1 << j, j] = dist[0, j + 1]
    for layer in range(2, n + 1):
        layer_masks = masks[popcount == layer]
        for j in range(n):
            with_j = layer_masks[(layer_masks >> j) & 1 == 1]
            prev = with_j ^ (1 << j)
            candidates = table[prev] + d_pts[:, j][None, :]
            best = np.argmin(candidates, axis=1)
            table[with_j, j] = candidates[np.arange(len(with_j)), best]
            parent[with_j, j] = best
    return table, parent, dist


def subset_path_costs(start: Sequence[float], points: Sequence[Sequence[float]]) -> FloatArray:
    """``costs[mask]``: the shortest open path from ``start`` through the subset ``mask``."""
    n = len(points)
    if n == 0:
        return np.zeros(1)
    table, _, _ = held_karp_tables(start, points)
    costs: FloatArray = table.min(axis=1)
    costs[0] = 0.0
    return costs


def subset_path_order(start: Sequence[float], points: Sequence[Sequence[float]],
                      mask: int) -> list[int]:
    """The optimal visiting order (indices into ``points``) of the subset ``mask``."""
    members = [i for i in range(len(points)) if mask >> i & 1]
    order, _ = exact_open_path(start, [points[i] for i in members])
    return [members[i] for i in order]


def nearest_neighbour_order(start: Sequence[float],
                            points: Sequence[Sequence[float]]) -> list[int]:
    """Visit the nearest unvisited point next, from ``start`` (ties: lowest index)."""
    remaining = list(range(len(points)))
    order: list[int] = []
    here: Sequence[float] = start
    while remaining:
        nxt = min(remaining, key=lambda i: (distance_m(here, points[i]), i))
        remaining.remove(nxt)
        order.append(nxt)
        here = points[nxt]
    return order


def anneal_open_path(start: Sequence[float], points: Sequence[Sequence[float]],
                     rng: random.Random, *, iterations: int = DEFAULT_SA_ITERATIONS,
                     initial: Sequence[int] | None = None) -> tuple[list[int], float]:
    """A near-optimal open path by simulated annealing with 2-opt (segment reversal) moves.

    Starts from ``initial`` (default: the nearest-neighbour path), cools geometrically
    from a temperature on the scale of the mean edge, and returns the best path seen
    and its length. Deterministic for a given ``rng`` state.
    """
    n = len(points)
    if iterations < 0:
        raise ValueError(f"iterations must be >= 0, got {iterations}")
    order = list(initial) if initial is not None else nearest_neighbour_order(start, points)
    _check_order(order, n)
    if n < 3:
        exact, cost = exact_open_path(start, points)
        return exact, cost
    dist = distance_matrix([tuple(start), *[tuple(p) for p in points]])
    # Node ids: 0 is the start, point i is node i + 1.
    nodes = [0] + [i + 1 for i in order]
    d = dist.tolist()
    cost = sum(d[a][b] for a, b in itertools.pairwise(nodes))
    best_nodes, best_cost = list(nodes), cost
    mean_edge = cost / n if cost > 0 else 1.0
    temp_start = _T_START_FRAC * mean_edge
    temp_end = _T_END_FRAC * mean_edge
    cooling = (temp_end / temp_start) ** (1.0 / max(iterations, 1))
    temp = temp_start
    last = n  # index of the last node in ``nodes``
    for _ in range(iterations):
        i = rng.randint(1, last)
        j = rng.randint(1, last)
        if i == j:
            temp *= cooling
            continue
        if i > j:
            i, j = j, i
        a, b = nodes[i - 1], nodes[i]
        c = nodes[j]
        if j < last:
            e = nodes[j + 1]
            delta = d[a][c] + d[b][e] - d[a][b] - d[c][e]
        else:
            delta = d[a][c] - d[a][b]
        if delta < 0 or rng.random() < math.exp(-delta / temp):
            nodes[i:j + 1] = nodes[i:j + 1][::-1]
            cost += delta
            if cost < best_cost - 1e-12:
                best_cost = cost
                best_nodes = list(nodes)
        temp *= cooling
    _two_opt_descent(best_nodes, d)
    best_order = [node - 1 for node in best_nodes[1:]]
    return best_order, path_cost_m(start, points, best_order)


def _two_opt_descent(nodes: list[int], d: list[list[float]]) -> None:
    """Apply improving 2-opt moves to the open path ``nodes`` (node 0 fixed) until none."""
    last = len(nodes) - 1
    improved = True
    while improved:
        improved = False
        for i in range(1, last):
            for j in range(i + 1, last + 1):
                a, b, c = nodes[i - 1], nodes[i], nodes[j]
                if j < last:
                    e = nodes[j + 1]
                    delta = d[a][c] + d[b][e] - d[a][b] - d[c][e]
                else:
                    delta = d[a][c] - d[a][b]
                if delta < -1e-9:
                    nodes[i:j + 1] = nodes[i:j + 1][::-1]
                    improved = True


def order_targets(start: Sequence[float], points: Sequence[Sequence[float]],
                  rng: random.Random, *, exact_max_targets: int = EXACT_MAX_TARGETS,
                  iterations: int = DEFAULT_SA_ITERATIONS) -> list[int]:
    """The paper's ordering: exact when ``len(points) <= exact_max_targets``, else annealing."""
    if len(points) <= exact_max_targets:
        return exact_open_path(start, points)[0]
    return anneal_open_path(start, points, rng, iterations=iterations)[0]


def _reconstruct(parent: npt.NDArray[np.int64], mask: int, last: int) -> list[int]:
    order: list[int] = []
    j = last
    while j >= 0:
        order.append(j)
        prev = int(parent[mask, j])
        mask ^= 1 << j
        j = prev
    order.reverse()
    return order


def _as_array(points: Sequence[Sequence[float]]) -> FloatArray:
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim != 2:
        raise ValueError("points must be a sequence of equal-length coordinate tuples")
    return arr


def _check_order(order: Sequence[int], n: int) -> None:
    if sorted(order) != list(range(n)):
        raise ValueError(f"order {list(order)!r} is not a permutation of {n} points")
