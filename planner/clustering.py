# Rule: pure efficient allocation (paper V.A): k-means++ clusters of the remaining targets,
# one per available vehicle, then the minimum-cost assignment of clusters to vehicles on
# vehicle-to-centre distance. No I/O; the random generator is handed in.
"""k-means++ clustering of targets and minimum-cost assignment of clusters to vehicles.

The clustering is k-means++ seeding (Arthur and Vassilvitskii, the paper's [18]) then
Lloyd iterations, ``n_init`` restarts, lowest inertia kept: the algorithm of
``sklearn.cluster.KMeans(init="k-means++")``, written in numpy because scikit-learn
spends about 10 ms of fixed overhead per restart on a few dozen points, and the leader
re-clusters every period of every simulated mission. The tests check it against
scikit-learn's inertia.
"""

from __future__ import annotations

import random
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.optimize import linear_sum_assignment

from planner.tsp import FloatArray, Point, distance_matrix

IntArray = npt.NDArray[np.int64]

DEFAULT_N_INIT = 10


@dataclass(frozen=True, slots=True)
class Clustering:
    """A partition of points: ``labels[i]`` is the cluster of point i; ``centres[c]`` its mean."""

    labels: tuple[int, ...]
    centres: tuple[Point, ...]


def cluster_points(points: Sequence[Sequence[float]], k: int, rng: random.Random, *,
                   n_init: int = DEFAULT_N_INIT) -> Clustering:
    """k-means++ clustering of ``points`` into at most ``k`` clusters.

    Fewer clusters are made when there are fewer distinct points than ``k``; every
    cluster returned is non-empty. ``rng`` seeds the k-means++ draws.
    """
    if k < 1:
        raise ValueError(f"k must be >= 1, got {k}")
    if not points:
        return Clustering((), ())
    arr = np.asarray(points, dtype=np.float64)
    distinct = len({tuple(p) for p in arr.tolist()})
    k_eff = min(k, distinct)
    gen = np.random.default_rng(rng.randrange(2**63))
    if k_eff == 1:
        centre = tuple(float(x) for x in arr.mean(axis=0))
        return Clustering(tuple(0 for _ in points), (centre,))
    best_labels: IntArray | None = None
    best_inertia = np.inf
    for _ in range(max(1, n_init)):
        labels_i, inertia = _lloyd(arr, kmeans_plus_plus(arr, k_eff, gen))
        if inertia < best_inertia - 1e-12:
            best_labels, best_inertia = labels_i, inertia
    assert best_labels is not None
    raw_labels = best_labels.tolist()
    # Renumber so that every label in 0..k'-1 is used (k-means can empty a cluster).
    used = sorted({int(x) for x in raw_labels})
    remap = {old: new for new, old in enumerate(used)}
    labels = tuple(remap[int(x)] for x in raw_labels)
    centres: list[Point] = []
    for new in range(len(used)):
        members = arr[[i for i, lab in enumerate(labels) if lab == new]]
        centres.append(tuple(float(x) for x in members.mean(axis=0)))
    return Clustering(labels, tuple(centres))


def assign_clusters(vehicle_positions: Sequence[Sequence[float]],
                    centres: Sequence[Sequence[float]]) -> list[int]:
    """The minimum total-distance matching of clusters to distinct vehicles.

    Returns ``vehicle_of[c]``, the index of the vehicle that gets cluster ``c``; needs
    at least as many vehicles as clusters.
    """
    if len(centres) > len(vehicle_positions):
        raise ValueError(f"{len(centres)} clusters but only {len(vehicle_positions)} vehicles")
    if not centres:
        return []
    cost = _cross_distances(vehicle_positions, centres).T  # rows: clusters
    rows, cols = linear_sum_assignment(cost)
    vehicle_of = [0] * len(centres)
    for r, c in zip(rows.tolist(), cols.tolist(), strict=True):
        vehicle_of[int(r)] = int(c)
    return vehicle_of


def efficient_allocation(vehicles: Mapping[str, Sequence[float]],
                         targets: Mapping[str, Sequence[float]], rng: random.Random, *,
                         n_init: int = DEFAULT_N_INIT) -> dict[str, str]:
    """Target id -> vehicle id: one k-means++ cluster per vehicle, matched by distance.

    Ids are processed in sorted order so the result depends only on the inputs and
    the ``rng`` state.
    """
    if not targets:
        return {}
    if not vehicles:
        raise ValueError("no vehicle to allocate targets to")
    vehicle_ids = sorted(vehicles)
    target_ids = sorted(targets)
    clustering = cluster_points([tuple(targets[t]) for t in target_ids], len(vehicle_ids), rng,
                                n_init=n_init)
    vehicle_of = assign_clusters([tuple(vehicles[v]) for v in vehicle_ids], clustering.centres)
    return {t: vehicle_ids[vehicle_of[lab]]
            for t, lab in zip(target_ids, clustering.labels, strict=True)}


def kmeans_plus_plus(arr: FloatArray, k: int, gen: np.random.Generator) -> FloatArray:
    """k-means++ seeding: each next centre drawn with probability proportional to D(x)^2."""
    n = arr.shape[0]
    centres = [arr[int(gen.integers(n))]]
    closest = ((arr - centres[0]) ** 2).sum(axis=1)
    for _ in range(1, k):
        total = float(closest.sum())
        if total <= 0.0:
            idx = int(gen.integers(n))
        else:
            idx = int(np.searchsorted(np.cumsum(closest), gen.random() * total, side="right"))
            idx = min(idx, n - 1)
        centres.append(arr[idx])
        closest = np.minimum(closest, ((arr - arr[idx]) ** 2).sum(axis=1))
    out: FloatArray = np.array(centres, dtype=np.float64)
    return out


def _lloyd(arr: FloatArray, centres: FloatArray, max_iter: int = 300
           ) -> tuple[IntArray, float]:
    """Lloyd iterations from ``centres``; an emptied cluster keeps its old centre."""
    labels: IntArray = np.zeros(arr.shape[0], dtype=np.int64)
    for _ in range(max_iter):
        d2 = ((arr[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2)
        labels = np.argmin(d2, axis=1)
        moved = centres.copy()
        for c in range(centres.shape[0]):
            members = arr[labels == c]
            if len(members):
                moved[c] = members.mean(axis=0)
        if np.allclose(moved, centres, rtol=0.0, atol=1e-9):
            break
        centres = moved
    d2 = ((arr[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2)
    labels = np.argmin(d2, axis=1)
    return labels, float(d2[np.arange(arr.shape[0]), labels].sum())


def _cross_distances(a: Sequence[Sequence[float]], b: Sequence[Sequence[float]]) -> FloatArray:
    both = distance_matrix([*[tuple(p) for p in a], *[tuple(p) for p in b]])
    out: FloatArray = both[: len(a), len(a):]
    return out
