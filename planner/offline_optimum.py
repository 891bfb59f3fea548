# Rule: pure reference solver for the "total distance / offline optimum" metric: all
# targets known up front, each vehicle on an open path from its start, minimum total
# distance. Exact for small instances, LKH-3 (elkai) beyond. No I/O.
"""The offline optimum of the multi-vehicle open-path problem.

Exact (``n <= EXACT_MAX_TARGETS``): one Held-Karp table per vehicle gives the shortest
open path from that vehicle's start through every subset of targets; a dynamic
programme over subsets then picks the partition of the targets among the vehicles with
the least total (for two vehicles, the best of ``c1[S] + c2[complement of S]``, one
vectorised pass; each vehicle beyond the second adds a 3^n submask loop).

LKH (larger ``n``): the standard transformation to one asymmetric TSP. The nodes are
one copy of each vehicle's start (a depot) and the targets; depot -> target costs the
distance from that start, target -> target the distance, and every arc into a depot is
free (a free return, and depot -> depot lets a vehicle stay idle). A tour through all
nodes, cut at the depots, is one open path per vehicle and costs their total. LKH-3
(``elkai``) solves it on integer millimetre weights; the returned figure is recomputed
in metres from the paths.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import elkai
import numpy as np

from planner.tsp import (
    FloatArray,
    distance_matrix,
    path_cost_m,
    subset_path_costs,
    subset_path_order,
)

EXACT_MAX_TARGETS = 12
LKH_RUNS = 10
_WEIGHT_SCALE = 1000.0  # metres -> integer millimetres for LKH


@dataclass(frozen=True, slots=True)
class OfflinePlan:
    """One open path per vehicle (indices into the targets), and their total length."""

    paths: tuple[tuple[int, ...], ...]
    total_m: float
    method: Literal["exact", "lkh"]



def offline_optimum(starts: Sequence[Sequence[float]], targets: Sequence[Sequence[float]], *,
                    exact_max_targets: int = EXACT_MAX_TARGETS,
                    lkh_runs: int = LKH_RUNS) -> OfflinePlan:
    """Minimum total distance for ``len(starts)`` vehicles to visit every target.

    Exact when ``len(targets) <= exact_max_targets`` (at most 16), LKH-3 otherwise.
    """
    if not starts:
        raise ValueError("at least one vehicle start is needed")
    if exact_max_targets > 16:
        raise ValueError("the exact solver accepts at most 16 targets")
    if len(targets) <= exact_max_targets:
        return _exact(starts, targets)
    return _lkh(starts, targets, lkh_runs)


def path_lengths_m(starts: Sequence[Sequence[float]], targets: Sequence[Sequence[float]],
                   plan: OfflinePlan) -> list[float]:
    """Each vehicle's path length in ``plan``."""
    return [path_cost_m(s, [targets[i] for i in p], list(range(len(p))))
            for s, p in zip(starts, plan.paths, strict=True)]


def brute_force_optimum(starts: Sequence[Sequence[float]],
                        targets: Sequence[Sequence[float]]) -> float:
    """The optimum by enumerating every assignment and every order (tiny instances only)."""
    m, n = len(starts), len(targets)
    if n > 7:
        raise ValueError("brute force is for at most 7 targets")
    best = float("inf")
    for owner in itertools.product(range(m), repeat=n):
        total = 0.0
        for v in range(m):
            mine = [targets[i] for i in range(n) if owner[i] == v]
            total += min(path_cost_m(starts[v], mine, list(p))
                         for p in itertools.permutations(range(len(mine))))
        best = min(best, total)
    return best


def _exact(starts: Sequence[Sequence[float]], targets: Sequence[Sequence[float]]) -> OfflinePlan:
    n = len(targets)
    full = (1 << n) - 1
    costs = [subset_path_costs(s, targets) for s in starts]
    # best[k][mask]: least total for vehicles 0..k covering exactly ``mask``; choice[k][mask]
    # is the subset vehicle k takes.
    best: list[FloatArray] = [costs[0]]
    choice: list[np.ndarray] = [np.arange(full + 1, dtype=np.int64)]
    for k in range(1, len(starts)):
        prev = best[-1]
        cur = np.full(full + 1, np.inf)
        pick = np.zeros(full + 1, dtype=np.int64)
        if k == len(starts) - 1:
            # the last vehicle: only the full set matters, one vectorised pass
            subs = np.arange(full + 1, dtype=np.int64)
            values = prev[full ^ subs] + costs[k][subs]
            pick[full] = int(np.argmin(values))
            cur[full] = values[pick[full]]
            best.append(cur)
            choice.append(pick)
            continue
        for mask in range(full + 1):
            sub = mask
            while True:
                value = prev[mask ^ sub] + costs[k][sub]
                if value < cur[mask]:
                    cur[mask] = value
                    pick[mask] = sub
                if sub == 0:
                    break
                sub = (sub - 1) & mask
        best.append(cur)
        choice.append(pick)
    subsets = [0] * len(starts)
    mask = full
    for k in range(len(starts) - 1, -1, -1):
        subsets[k] = int(choice[k][mask])
        mask ^= subsets[k]
    paths = tuple(tuple(subset_path_order(s, targets, sub)) if sub else ()
                  for s, sub in zip(starts, subsets, strict=True))
    plan = OfflinePlan(paths, 0.0, "exact")
    return OfflinePlan(paths, sum(path_lengths_m(starts, targets, plan)), "exact")


def _lkh(starts: Sequence[Sequence[float]], targets: Sequence[Sequence[float]],
         runs: int) -> OfflinePlan:
    m, n = len(starts), len(targets)
    dist = distance_matrix([*[tuple(s) for s in starts], *[tuple(t) for t in targets]])
    weights = np.rint(dist * _WEIGHT_SCALE).astype(np.int64)
    weights[:, :m] = 0  # every arc into a depot is free
    matrix = weights.tolist()
    tour = elkai.DistanceMatrix(matrix).solve_tsp(runs=runs)[:-1]
    first_depot = next(i for i, node in enumerate(tour) if node < m)
    tour = tour[first_depot:] + tour[:first_depot]
    paths: list[list[int]] = [[] for _ in range(m)]
    current = -1
    for node in tour:
        if node < m:
            current = node
        else:
            paths[current].append(node - m)
    if sorted(i for p in paths for i in p) != list(range(n)):
        raise RuntimeError("LKH returned a tour that does not visit every target once")
    plan = OfflinePlan(tuple(tuple(p) for p in paths), 0.0, "lkh")
    return OfflinePlan(plan.paths, sum(path_lengths_m(starts, targets, plan)), "lkh")
