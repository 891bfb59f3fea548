# Rule: pure greedy allocation (paper V.B): each vehicle's tour is the nearest-neighbour
# path of its assigned targets from its position; a new target goes to the vehicle
# whose tour grows least. No I/O, no randomness.
"""Greedy nearest-neighbour tours and cheapest insertion of a new target."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from planner.tsp import nearest_neighbour_order, path_cost_m


@dataclass(frozen=True, slots=True)
class VehiclePlan:
    """What the greedy allocator knows of a vehicle: where it is and what it must visit."""

    position: tuple[float, ...]
    assigned: tuple[tuple[float, ...], ...] = ()


def nn_tour_cost_m(start: Sequence[float], points: Sequence[Sequence[float]]) -> float:
    """Length of the nearest-neighbour open path from ``start`` through ``points``."""
    return path_cost_m(start, points, nearest_neighbour_order(start, points))


def insertion_increase_m(plan: VehiclePlan, new_point: Sequence[float]) -> float:
    """How much the vehicle's nearest-neighbour tour grows when ``new_point`` is added."""
    before = nn_tour_cost_m(plan.position, plan.assigned)
    after = nn_tour_cost_m(plan.position, [*plan.assigned, tuple(new_point)])
    return after - before


def choose_vehicle(plans: Mapping[str, VehiclePlan], new_point: Sequence[float]) -> str:
    """The vehicle whose nearest-neighbour tour grows least (ties: smallest id)."""
    if not plans:
        raise ValueError("no vehicle to choose from")
    return min(sorted(plans), key=lambda v: insertion_increase_m(plans[v], new_point))
