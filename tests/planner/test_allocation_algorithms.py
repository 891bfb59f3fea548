# Rule: the pure allocation algorithms on constructed instances with known answers.
"""k-means++ clusters and their assignment; greedy insertion; the offline optimum."""

from __future__ import annotations

import random
from collections.abc import Sequence

import pytest

from planner.clustering import assign_clusters, cluster_points, efficient_allocation
from planner.greedy import VehiclePlan, choose_vehicle, insertion_increase_m, nn_tour_cost_m
from planner.offline_optimum import brute_force_optimum, offline_optimum, path_lengths_m


def _blob(rng: random.Random, cx: float, cy: float, n: int) -> list[tuple[float, ...]]:
    return [(cx + rng.uniform(-3, 3), cy + rng.uniform(-3, 3), 0.0) for _ in range(n)]


def test_two_obvious_clusters_go_to_the_nearer_vehicles() -> None:
    rng = random.Random(1)
    west = _blob(rng, 0.0, 0.0, 5)
    east = _blob(rng, 100.0, 0.0, 5)
    targets = {f"target/{i}": p for i, p in enumerate(west + east)}
    # vehicle a sits by the east blob, b by the west one: the assignment must cross ids
    vehicles = {"vehicle/a": (95.0, 10.0, 0.0), "vehicle/b": (5.0, 10.0, 0.0)}
    alloc = efficient_allocation(vehicles, targets, random.Random(2))
    assert {alloc[f"target/{i}"] for i in range(5)} == {"vehicle/b"}
    assert {alloc[f"target/{i}"] for i in range(5, 10)} == {"vehicle/a"}


def test_fewer_targets_than_vehicles_make_fewer_clusters() -> None:
    vehicles = {"vehicle/a": (0.0, 0.0, 0.0), "vehicle/b": (50.0, 0.0, 0.0),
                "vehicle/c": (100.0, 0.0, 0.0)}
    alloc = efficient_allocation(vehicles, {"target/1": (99.0, 1.0, 0.0),
                                            "target/2": (1.0, 1.0, 0.0)}, random.Random(0))
    assert alloc == {"target/1": "vehicle/c", "target/2": "vehicle/a"}
    same = cluster_points([(1.0, 1.0), (1.0, 1.0)], 3, random.Random(0))
    assert same.labels == (0, 0) and len(same.centres) == 1


def test_cluster_labels_are_dense_and_centres_are_means() -> None:
    rng = random.Random(4)
    pts = _blob(rng, 0, 0, 6) + _blob(rng, 50, 50, 6) + _blob(rng, 0, 80, 6)
    c = cluster_points(pts, 3, random.Random(5))
    assert sorted(set(c.labels)) == [0, 1, 2]
    for lab, centre in enumerate(c.centres):
        members = [p for p, lb in zip(pts, c.labels, strict=True) if lb == lab]
        assert len(members) == 6
        assert centre[0] == pytest.approx(sum(p[0] for p in members) / 6)


def test_assignment_minimises_total_distance() -> None:
    # greedy-by-cluster would give centre 0 to vehicle 0 (distance 1) and centre 1 to
    # vehicle 1 (distance 10): total 11. The optimum crosses: 2 + 2 = 4.
    vehicles = [(0.0, 0.0), (3.0, 0.0)]
    centres = [(1.0, 0.0), (-2.0, 0.0)]
    assert assign_clusters(vehicles, centres) == [1, 0]
    with pytest.raises(ValueError):
        assign_clusters([(0.0, 0.0)], centres)


def test_greedy_insertion_picks_min_increase_vehicle() -> None:
    plans = {
        # near the new point but its tour heads away: inserting costs a detour
        "vehicle/a": VehiclePlan((10.0, 0.0), ((30.0, 0.0), (40.0, 0.0))),
        # farther from the new point, but the new point extends its tour least
        "vehicle/b": VehiclePlan((0.0, 20.0), ((0.0, 12.0),)),
    }
    new = (0.0, 5.0)
    inc = {v: insertion_increase_m(p, new) for v, p in plans.items()}
    assert inc["vehicle/b"] == pytest.approx(7.0)  # 20 -> 12 -> 5
    assert inc["vehicle/a"] > inc["vehicle/b"]
    assert choose_vehicle(plans, new) == "vehicle/b"
    assert nn_tour_cost_m((0.0, 0.0), [(2.0, 0.0), (1.0, 0.0)]) == pytest.approx(2.0)
    tie = {"vehicle/z": VehiclePlan((1.0, 0.0)), "vehicle/y": VehiclePlan((-1.0, 0.0))}
    assert choose_vehicle(tie, (0.0, 0.0)) == "vehicle/y"


@pytest.mark.parametrize(("m", "n"), [(1, 4), (2, 3), (2, 5), (2, 6), (3, 5)])
def test_offline_optimum_matches_brute_force(m: int, n: int) -> None:
    rng = random.Random(10 * m + n)
    for _ in range(2):
        starts = [(rng.uniform(0, 50), rng.uniform(0, 50), 0.0) for _ in range(m)]
        targets = [(rng.uniform(0, 50), rng.uniform(0, 50), 0.0) for _ in range(n)]
        brute = brute_force_optimum(starts, targets)
        exact = offline_optimum(starts, targets)
        lkh = offline_optimum(starts, targets, exact_max_targets=0)
        assert exact.method == "exact" and lkh.method == "lkh"
        assert exact.total_m == pytest.approx(brute, rel=1e-9)
        assert lkh.total_m == pytest.approx(brute, rel=1e-4)
        for plan in (exact, lkh):
            assert sorted(i for p in plan.paths for i in p) == list(range(n))
            assert sum(path_lengths_m(starts, targets, plan)) == pytest.approx(plan.total_m)


@pytest.mark.parametrize("n", [10, 14])
def test_lkh_matches_exact(n: int) -> None:
    rng = random.Random(77 + n)
    for _ in range(3):
        starts = [(50.0, 50.0, 0.0), (50.0, 50.0, 0.0)]
        targets = [(rng.uniform(0, 100), rng.uniform(0, 100), 0.0) for _ in range(n)]
        exact = offline_optimum(starts, targets, exact_max_targets=16)
        lkh = offline_optimum(starts, targets, exact_max_targets=0)
        assert exact.method == "exact"
        assert lkh.total_m == pytest.approx(exact.total_m, rel=1e-4)


def _inertia(pts: Sequence[tuple[float, ...]], labels: Sequence[int]) -> float:
    total = 0.0
    for lab in set(labels):
        members = [p for p, lb in zip(pts, labels, strict=True) if lb == lab]
        centre = [sum(c) / len(members) for c in zip(*members, strict=True)]
        total += sum(sum((a - b) ** 2 for a, b in zip(p, centre, strict=True)) for p in members)
    return total


@pytest.mark.parametrize("k", [2, 3])
def test_kmeans_matches_scikit_learn_inertia(k: int) -> None:
    from sklearn.cluster import KMeans

    """Both are Lloyd local optima from k-means++ seeds: equal on average, neither always."""
    rng = random.Random(50 + k)
    ratios = []
    for instance in range(10):
        pts = [(rng.uniform(0, 80), rng.uniform(0, 80), 10.0) for _ in range(20)]
        ours = _inertia(pts, cluster_points(pts, k, random.Random(instance)).labels)
        model = KMeans(n_clusters=k, init="k-means++", n_init=10, random_state=instance)
        theirs = _inertia(pts, [int(x) for x in model.fit_predict(pts)])
        ratios.append(ours / theirs)
    assert max(ratios) < 1.05
    assert sum(ratios) / len(ratios) < 1.01
