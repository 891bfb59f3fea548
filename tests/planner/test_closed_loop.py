# Rule: the planners together finish a mission on a perfect link, with every method.
"""Allocator + executors through one shared LocalClient: every target inspected once."""

from __future__ import annotations

import random

import pytest

from planner.offline_optimum import offline_optimum
from tests.planner.closed_loop import run_closed_loop


@pytest.mark.parametrize("method", ["efficient", "greedy", "improved"])
def test_mission_completes_and_each_target_is_inspected_once(method: str) -> None:
    rng = random.Random(21)
    targets = [(rng.uniform(0, 80), rng.uniform(0, 80), 10.0) for _ in range(6)]
    starts = [(38.0, 40.0, 10.0), (42.0, 40.0, 10.0)]
    result = run_closed_loop(method, targets, starts, seed=2, detection_period_s=30.0,  # type: ignore[arg-type]
                             speed_mps=2.0, inspection_s=20.0, dt_s=2.0)
    assert result.completed
    done = sorted(t for seq in result.inspected.values() for t in seq)
    assert done == sorted(f"target/{i + 1}" for i in range(6))
    # no plan can beat the offline optimum (all targets known at the start)
    optimum = offline_optimum(starts, targets).total_m
    assert result.total_distance_m >= optimum - 1e-6
    assert result.completion_s >= 6 * 30.0
