# Rule: pure "improved" allocation: the efficient method's k-means++ seed and the current
# assignment both go through a cross-vehicle local search (relocate and swap targets,
# each route 2-opt ordered from the vehicle's position); the better plan wins, ties keep
# the current one. Objective: total open-path length plus a makespan term. No I/O.
"""Allocation by local search over whole-team routes, started from k-means++ and from now."""

from __future__ import annotations

import itertools
import random
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from planner.clustering import efficient_allocation
from planner.tsp import distance_m, nearest_neighbour_order

DEFAULT_MAKESPAN_WEIGHT = 0.25
"""Metres of objective per metre of the longest route (0: minimum total only)."""
_MIN_GAIN_M = 1e-6


@dataclass(frozen=True, slots=True)
class TeamPlan:
    """An allocation and its figures: routes are target ids in visiting order."""

    routes: Mapping[str, tuple[str, ...]]
    total_m: float
    makespan_m: float
    objective_m: float


def route_order(start: Sequence[float], points: Mapping[str, Sequence[float]]) -> list[str]:
    """A good open path through ``points`` from ``start``: nearest neighbour, then 2-opt."""
    ids = sorted(points)
    pts = [tuple(points[i]) for i in ids]
    order = nearest_neighbour_order(start, pts)
    nodes = [tuple(start)] + [pts[i] for i in order]
    improved = True
    while improved:
        improved = False
        for i in range(1, len(nodes) - 1):
            for j in range(i + 1, len(nodes)):
                a, b, c = nodes[i - 1], nodes[i], nodes[j]
                old = distance_m(a, b)
                new = distance_m(a, c)
                if j + 1 < len(nodes):
                    e = nodes[j + 1]
                    old += distance_m(c, e)
                    new += distance_m(b, e)
                if new < old - 1e-9:
                    nodes[i:j + 1] = nodes[i:j + 1][::-1]
                    order[i - 1:j] = order[i - 1:j][::-1]
                    improved = True
    return [ids[i] for i in order]


class _Evaluator:
    """Route lengths per (vehicle, set of targets), memoised."""

    def __init__(self, starts: Mapping[str, Sequence[float]],
                 points: Mapping[str, Sequence[float]], service_m: float = 0.0) -> None:
        self.starts = starts
        self.points = points
        self.service_m = service_m
        self._cache: dict[tuple[str, frozenset[str]], tuple[float, tuple[str, ...]]] = {}

    def route(self, vehicle: str, targets: frozenset[str]) -> tuple[float, tuple[str, ...]]:
        key = (vehicle, targets)
        hit = self._cache.get(key)
        if hit is None:
            start = self.starts[vehicle]
            order = route_order(start, {t: self.points[t] for t in targets})
            length = 0.0
            here = tuple(start)
            for t in order:
                length += distance_m(here, self.points[t])
                here = tuple(self.points[t])
            hit = (length, tuple(order))
            self._cache[key] = hit
        return hit

    def objective(self, sets: Mapping[str, frozenset[str]], weight: float) -> float:
        lengths = [self.route(v, s)[0] for v, s in sets.items()]
        busy = [length + self.service_m * len(s)
                for length, s in zip(lengths, sets.values(), strict=True)]
        return sum(lengths) + weight * max(busy, default=0.0)


def improved_plan(vehicles: Mapping[str, Sequence[float]], targets: Mapping[str, Sequence[float]],
                  rng: random.Random, *, commitments: Mapping[str, Sequence[str]] | None = None,
                  makespan_weight: float = DEFAULT_MAKESPAN_WEIGHT, service_m: float = 0.0,
                  max_passes: int = 50) -> TeamPlan:
    """The improved allocation with its routes and figures (see the module comment).

    ``commitments[v]`` lists targets currently assigned to ``v``; those still in
    ``targets`` form the second starting plan, with every other target inserted
    where it lengthens the objective least. The objective is the total route length
    plus ``makespan_weight`` times the largest ``route length + service_m * targets``:
    ``service_m`` is the time an inspection takes expressed in metres of travel
    (duration times speed), so the makespan term balances the inspection work too.
    """
    if not vehicles:
        raise ValueError("no vehicle to allocate targets to")
    if makespan_weight < 0:
        raise ValueError(f"makespan_weight must be >= 0, got {makespan_weight}")
    if service_m < 0:
        raise ValueError(f"service_m must be >= 0, got {service_m}")
    team = sorted(vehicles)
    ev = _Evaluator(vehicles, targets, service_m)
    seeds: list[dict[str, frozenset[str]]] = []
    current = _from_commitments(team, targets, commitments or {}, ev, makespan_weight)
    seeds.append(current)
    if targets:
        kmeans = efficient_allocation(vehicles, targets, rng)
        seeds.append({v: frozenset(t for t, o in kmeans.items() if o == v) for v in team})
    best = None
    best_obj = float("inf")
    for seed in seeds:
        sets = _local_search(seed, ev, makespan_weight, max_passes)
        obj = ev.objective(sets, makespan_weight)
        if obj < best_obj - _MIN_GAIN_M:
            best, best_obj = sets, obj
    assert best is not None
    lengths = {v: ev.route(v, best[v])[0] for v in team}
    return TeamPlan({v: ev.route(v, best[v])[1] for v in team}, sum(lengths.values()),
                    max(lengths.values()), best_obj)


def improved_allocation(vehicles: Mapping[str, Sequence[float]],
                        targets: Mapping[str, Sequence[float]], rng: random.Random, *,
                        commitments: Mapping[str, Sequence[str]] | None = None,
                        makespan_weight: float = DEFAULT_MAKESPAN_WEIGHT,
                        service_m: float = 0.0) -> dict[str, str]:
    """Target id -> vehicle id by ``improved_plan``."""
    plan = improved_plan(vehicles, targets, rng, commitments=commitments,
                         makespan_weight=makespan_weight, service_m=service_m)
    return {t: v for v, route in plan.routes.items() for t in route}


def _from_commitments(team: Sequence[str], targets: Mapping[str, Sequence[float]],
                      commitments: Mapping[str, Sequence[str]], ev: _Evaluator,
                      weight: float) -> dict[str, frozenset[str]]:
    sets = {v: frozenset(t for t in commitments.get(v, ()) if t in targets) for v in team}
    taken = set().union(*sets.values())
    for t in sorted(set(targets) - taken):
        best_v = min(team, key=lambda v: (ev.objective({**sets, v: sets[v] | {t}}, weight), v))
        sets[best_v] = sets[best_v] | {t}
    return sets


def _local_search(sets: dict[str, frozenset[str]], ev: _Evaluator, weight: float,
                  max_passes: int) -> dict[str, frozenset[str]]:
    sets = dict(sets)
    obj = ev.objective(sets, weight)
    team = sorted(sets)
    for _ in range(max_passes):
        improved = False
        for a, b in itertools.permutations(team, 2):
            for t in sorted(sets[a]):  # relocate t from a to b
                trial = {**sets, a: sets[a] - {t}, b: sets[b] | {t}}
                trial_obj = ev.objective(trial, weight)
                if trial_obj < obj - _MIN_GAIN_M:
                    sets, obj, improved = trial, trial_obj, True
        for a, b in itertools.combinations(team, 2):
            for t, u in itertools.product(sorted(sets[a]), sorted(sets[b])):
                if t not in sets[a] or u not in sets[b]:
                    continue
                trial = {**sets, a: (sets[a] - {t}) | {u}, b: (sets[b] - {u}) | {t}}
                trial_obj = ev.objective(trial, weight)
                if trial_obj < obj - _MIN_GAIN_M:
                    sets, obj, improved = trial, trial_obj, True
        if not improved:
            break
    return sets
