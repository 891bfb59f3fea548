# Rule: a benchmark, not a test: it measures and prints figures; it asserts nothing.
"""Planner figures: TSP quality and speed, and allocators against the offline optimum.

Run from the repository root: ``.venv/bin/python -m benchmarks.bench_tsp [--quick]``.

1. Open-path TSP from the centre of a 100 m square: simulated annealing (10^4 2-opt
   iterations) against exact Held-Karp (n <= 12) or LKH-3 (larger n), and run times.
2. Offline allocation (all targets known at the start, vehicles at their starts):
   efficient (k-means++ + exact/SA order), greedy (insertion + nearest neighbour) and
   improved, as total distance over the offline optimum.
3. Online, on a perfect link (``tests/planner/closed_loop.py``: allocator and executors
   on one shared world model): the paper's mission values (80 m square, 20 targets one
   per minute, 0.5 m/s, 150 s inspections, two vehicles starting at the centre, re-plan
   every 60 s): total distance over the offline optimum, and completion time.
   ``improved+s`` passes the allocator ``service_m`` = 150 s * 0.5 m/s = 75 m.
4. With ``--missions``: the real simulated mission driver (``mission.sim_driver``:
   SimTeam, sync core, lossy channel, ``mission/scenarios/paper.toml``), experiment-2 seeds
   (1500-1509, 20 targets, rate 0) and experiment-1 seeds (1000-1009, 10 targets, rates 0
   and 0.8). ``improved+s`` is the improved allocator given ``service_m`` = inspection
   duration * speed, patched into the driver's ``Allocator`` (the driver does not pass it).
"""

from __future__ import annotations

import argparse
import functools
import random
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # finds tests/ as a script too

from planner.allocator import Allocator
from planner.clustering import efficient_allocation
from planner.greedy import VehiclePlan, choose_vehicle, nn_tour_cost_m
from planner.improved import improved_plan
from planner.offline_optimum import offline_optimum
from planner.tsp import anneal_open_path, exact_open_path, order_targets, path_cost_m
from tests.planner.closed_loop import run_closed_loop

P3 = tuple[float, float, float]


def _uniform(rng: random.Random, n: int, side_m: float, depth_m: float = 10.0) -> list[P3]:
    return [(rng.uniform(0, side_m), rng.uniform(0, side_m), depth_m) for _ in range(n)]


def _timed(fn: Callable[[], float]) -> tuple[float, float]:
    t0 = time.perf_counter()
    value = fn()
    return value, (time.perf_counter() - t0) * 1000.0


def bench_tsp(instances: int) -> None:
    print("== open-path TSP: annealing (10^4 iterations) vs reference ==")
    print(f"{'n':>3} {'ref':>6} {'gap mean %':>10} {'gap max %':>9} {'SA ms':>7} {'ref ms':>7}")
    for n in (8, 10, 12, 16, 20, 50):
        rng = random.Random(1000 + n)
        gaps, sa_ms, ref_ms = [], [], []
        for i in range(instances):
            start = (50.0, 50.0, 10.0)
            pts = _uniform(rng, n, 100.0)
            if n <= 12:
                ref, ms = _timed(lambda s=start, p=pts: exact_open_path(s, p)[1])  # type: ignore[misc]
                kind = "exact"
            else:
                ref, ms = _timed(lambda s=start, p=pts: offline_optimum(  # type: ignore[misc]
                    [s], p, exact_max_targets=0).total_m)
                kind = "LKH"
            sa, sms = _timed(lambda s=start, p=pts, k=i: anneal_open_path(  # type: ignore[misc]
                s, p, random.Random(k))[1])
            gaps.append(100.0 * (sa / ref - 1.0))
            sa_ms.append(sms)
            ref_ms.append(ms)
        print(f"{n:>3} {kind:>6} {statistics.mean(gaps):>10.2f} {max(gaps):>9.2f} "
              f"{statistics.median(sa_ms):>7.1f} {statistics.median(ref_ms):>7.1f}")


def _route_total(starts: Sequence[P3], targets: Sequence[P3], owner: dict[int, int],
                 rng: random.Random) -> float:
    total = 0.0
    for v, s in enumerate(starts):
        mine = [targets[i] for i in sorted(owner) if owner[i] == v]
        order = order_targets(s, mine, rng)
        total += path_cost_m(s, mine, order)
    return total


def bench_offline(instances: int, n_targets: int) -> None:
    print(f"== offline allocation, {n_targets} targets, 2 vehicles at the centre of 80 m: "
          "total / optimum ==")
    ratios: dict[str, list[float]] = {"efficient": [], "greedy": [], "improved": []}
    for k in range(instances):
        rng = random.Random(k)
        targets = _uniform(rng, n_targets, 80.0)
        starts: list[P3] = [(38.0, 40.0, 10.0), (42.0, 40.0, 10.0)]
        opt = offline_optimum(starts, targets).total_m
        vehicles = {f"v{v}": s for v, s in enumerate(starts)}
        points = {f"t{i:02d}": p for i, p in enumerate(targets)}
        km = efficient_allocation(vehicles, points, random.Random(k))
        owner = {i: int(km[f"t{i:02d}"][1:]) for i in range(n_targets)}
        ratios["efficient"].append(_route_total(starts, targets, owner, random.Random(k)) / opt)
        assigned: dict[str, list[P3]] = {v: [] for v in vehicles}
        for i in range(n_targets):
            plans = {v: VehiclePlan(vehicles[v], tuple(assigned[v])) for v in vehicles}
            assigned[choose_vehicle(plans, targets[i])].append(targets[i])
        ratios["greedy"].append(sum(nn_tour_cost_m(vehicles[v], assigned[v])
                                    for v in vehicles) / opt)
        plan = improved_plan(vehicles, points, random.Random(k))
        ratios["improved"].append(plan.total_m / opt)
    for name, r in ratios.items():
        print(f"  {name:>9}: {statistics.mean(r):.3f} ± {statistics.stdev(r):.3f}")


def bench_online(instances: int, n_targets: int) -> None:
    print(f"== online on a perfect link, paper values, {n_targets} targets, "
          f"{instances} sets ==")
    print(f"  {'method':>10} {'distance m':>15} {'/ optimum':>13} {'time min':>12} "
          f"{'wall s':>7}")
    service_m = 150.0 * 0.5  # inspection duration times speed
    variants = [("efficient", {}), ("greedy", {}), ("improved", {}),
                ("improved+s", {"service_m": service_m})]
    for label, options in variants:
        method = label.split("+")[0]
        dist, ratio, minutes = [], [], []
        t0 = time.perf_counter()
        for k in range(instances):
            rng = random.Random(k)
            targets = _uniform(rng, n_targets, 80.0)
            starts: list[P3] = [(38.0, 40.0, 10.0), (42.0, 40.0, 10.0)]
            res = run_closed_loop(method, targets, starts, seed=k,  # type: ignore[arg-type]
                                  allocator_options=options)
            if not res.completed:
                print(f"  {method}: set {k} did not complete")
                continue
            opt = offline_optimum(starts, targets).total_m
            dist.append(res.total_distance_m)
            ratio.append(res.total_distance_m / opt)
            minutes.append(res.completion_s / 60.0)
        wall = time.perf_counter() - t0
        print(f"  {label:>10} {statistics.mean(dist):>8.1f} ± {statistics.stdev(dist):>5.1f} "
              f"{statistics.mean(ratio):>6.3f} ± {statistics.stdev(ratio):.3f} "
              f"{statistics.mean(minutes):>5.2f} ± {statistics.stdev(minutes):.2f} {wall:>7.1f}")


def bench_missions(per: float, n_targets: int, sets: int, base_seed: int) -> None:
    import mission.sim_driver as ms
    from mission.scenario import load_scenario

    sc = load_scenario()
    service_m = sc.inspection_duration_s * sc.inspection_speed_mps
    print(f"== mission driver, {n_targets} targets, rate {per}, seeds {base_seed}.."
          f"{base_seed + sets - 1} (service_m {service_m:.0f}) ==")
    for label in ("efficient", "greedy", "improved", "improved+s"):
        method = label.split("+")[0]
        setattr(ms, "Allocator",  # noqa: B010 (patching the driver's name on purpose)
                functools.partial(Allocator, service_m=service_m)
                if label.endswith("+s") else Allocator)
        dist, ratio, minutes = [], [], []
        for i in range(sets):
            res = ms.run_mission(ms.MissionConfig(sc, seed=base_seed + i, method=method,
                                                  targets=n_targets, packet_error_rate=per))
            if not res.completed:
                print(f"  {label}: seed {base_seed + i} did not complete")
                continue
            dist.append(res.summary["total_distance_m"])
            ratio.append(res.summary["optimum_ratio"])
            minutes.append(res.summary["completion_time_s"] / 60.0)
        print(f"  {label:>10} {statistics.mean(dist):>8.1f} ± {statistics.stdev(dist):>5.1f} "
              f"{statistics.mean(ratio):>6.3f} ± {statistics.stdev(ratio):.3f} "
              f"{statistics.mean(minutes):>5.2f} ± {statistics.stdev(minutes):.2f}")
    setattr(ms, "Allocator", Allocator)  # noqa: B010


def _mission_rows(label: str, per: float, n_targets: int,
                  seeds: range) -> list[tuple[float, float]]:
    import mission.sim_driver as ms
    from mission.scenario import load_scenario

    sc = load_scenario()
    service_m = sc.inspection_duration_s * sc.inspection_speed_mps
    setattr(ms, "Allocator",  # noqa: B010 (patching the driver's name on purpose)
            functools.partial(Allocator, service_m=service_m)
            if label.endswith("+s") else Allocator)
    rows = []
    try:
        for seed in seeds:
            res = ms.run_mission(ms.MissionConfig(sc, seed=seed, method=label.split("+")[0],
                                                  targets=n_targets, packet_error_rate=per))
            rows.append((res.summary["total_distance_m"], res.summary["completion_time_s"])
                        if res.completed else (float("nan"), float("nan")))
    finally:
        setattr(ms, "Allocator", Allocator)  # noqa: B010
    return rows


def bench_paired(per: float, n_targets: int, seeds: range) -> None:
    """improved+s minus efficient on the same seeds: mean difference and its standard error."""
    base = _mission_rows("efficient", per, n_targets, seeds)
    new = _mission_rows("improved+s", per, n_targets, seeds)
    pairs = [(b, n) for b, n in zip(base, new, strict=True)
             if b[0] == b[0] and n[0] == n[0]]  # both completed (not NaN)
    dd = [n[0] - b[0] for b, n in pairs]
    dt = [(n[1] - b[1]) / 60.0 for b, n in pairs]
    k = len(pairs)
    print(f"== paired, improved+s - efficient, {n_targets} targets, rate {per}, "
          f"{k}/{len(seeds)} seeds both completed ==")
    print(f"  distance {statistics.mean(dd):+.1f} m ± {statistics.stdev(dd) / k ** 0.5:.1f} (s.e.)"
          f", {100 * statistics.mean(dd) / statistics.mean(b[0] for b, _ in pairs):+.1f} %; "
          f"better in {sum(d < 0 for d in dd)}/{k}")
    print(f"  time {statistics.mean(dt):+.2f} min ± {statistics.stdev(dt) / k ** 0.5:.2f} (s.e.); "
          f"faster in {sum(d < 0 for d in dt)}/{k}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer instances")
    parser.add_argument("--missions", action="store_true",
                        help="only the mission-driver comparison (section 4)")
    parser.add_argument("--paired", type=int, metavar="N", default=0,
                        help="only a paired improved+s vs efficient comparison on N seeds")
    args = parser.parse_args()
    if args.paired:
        bench_paired(0.0, 20, range(1500, 1500 + args.paired))
        bench_paired(0.8, 10, range(1000, 1000 + args.paired))
        return
    if args.missions:
        bench_missions(0.0, 20, 10, 1500)
        bench_missions(0.0, 10, 10, 1000)
        bench_missions(0.8, 10, 10, 1000)
        return
    n = 3 if args.quick else 10
    bench_tsp(n)
    for targets in (10, 20):
        bench_offline(n if args.quick else 40, targets)
    for targets in (10, 20):
        bench_online(n, targets)


if __name__ == "__main__":
    main()
