# Rule: pure efficient allocation (paper V.A): k-means++ clusters of the remaining targets,
# one per available vehicle, then the minimum-cost assignment of clusters to vehicles on
# vehicle-to-centre distance. No I/O; the random generator is handed in.
"""k-means++ clustering of targets and minimum-cost assignment of clusters to vehicles."""

from __future__ import annotations

import random
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from sklearn.cluster import KMeans

from planner.tsp import FloatArray, Point, distance_matrix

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
    cluster returned is non-empty. ``rng`` seeds scikit-learn's k-means.
    """
    if k < 1:
        raise ValueError(f"k must be >= 1, got {k}")
    if not points:
        return Clustering((), ())
    arr = np.asarray(points, dtype=np.float64)
    distinct = len({tuple(p) for p in arr.tolist()})
    k_eff = min(k, distinct)
    seed = rng.randrange(2**31 - 1)
    if k_eff == 1:
        centre = tuple(float(x) for x in arr.mean(axis=0))
        return Clustering(tuple(0 for _ in points), (centre,))
    model = KMeans(n_clusters=k_eff, init="k-means++", n_init=n_init, random_state=seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        raw_labels = model.fit_predict(arr)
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


def _cross_distances(a: Sequence[Sequence[float]], b: Sequence[Sequence[float]]) -> FloatArray:
    both = distance_matrix([*[tuple(p) for p in a], *[tuple(p) for p in b]])
    out: FloatArray = both[: len(a), len(a):]
    return out
