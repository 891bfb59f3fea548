# Rule: a diagnostic prints, it asserts nothing. It draws single faults at random (which
# vehicle, when, how long a cut) on random seeds, runs each mission in the simulated
# driver and prints the ones with a duplicate inspection or that did not complete, with
# the `auvwm mission` flags that replay them. The draw is seeded: the same --seed gives
# the same missions.
"""Random single faults: duplicates and incomplete missions the fixed experiment misses.

    .venv/bin/python benchmarks/random_faults.py --seed 4 --missions 150
    .venv/bin/python benchmarks/random_faults.py --seed 5 --missions 100 \\
        --cut-min-s 1200 --cut-max-s 2400
"""

from __future__ import annotations

import argparse
import random
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

METHODS = ("efficient", "greedy", "improved", "auction")
RATES = (0.0, 0.2, 0.4, 0.6, 0.8)
KINDS = ("inspection_lost", "leader_lost", "inspection_cut", "leader_cut")


@dataclass(frozen=True)
class Draw:
    """One mission: its method, rate, seed and one fault as ``auvwm mission`` flags."""

    method: str
    packet_error_rate: float
    seed: int
    flag: str
    value: str

    def flags(self) -> str:
        return (f"--method {self.method} --packet-error-rate {self.packet_error_rate} "
                f"--seed {self.seed} --targets 10 {self.flag} {self.value}")


def draws(seed: int, missions: int, cut_min_s: float, cut_max_s: float) -> list[Draw]:
    """``missions`` random single-fault missions (seeds 50000-59999, faults at 200-1800 s)."""
    rng = random.Random(seed)
    out = []
    for _ in range(missions):
        mission_seed = rng.randrange(50000, 59999)
        method, rate, kind = rng.choice(METHODS), rng.choice(RATES), rng.choice(KINDS)
        vehicle = "sauv1" if kind.startswith("leader") else rng.choice(("iauv1", "iauv2"))
        at_s = round(rng.uniform(200.0, 1800.0), 1)
        if kind.endswith("lost"):
            out.append(Draw(method, rate, mission_seed, "--fail", f"{vehicle}@{at_s}"))
        else:
            end_s = at_s + rng.uniform(cut_min_s, cut_max_s)
            out.append(Draw(method, rate, mission_seed, "--partition",
                            f"{vehicle}@{at_s}-{end_s:.1f}"))
    return out


def run(draw: Draw) -> tuple[Draw, bool, int, float | None]:
    """Run one mission; (draw, completed, duplicate inspections, completion time s)."""
    from mission.config import MissionConfig
    from mission.faults import fault_plan
    from mission.scenario import load_scenario
    from mission.sim_driver import run_mission

    fails = (draw.value,) if draw.flag == "--fail" else ()
    cuts = (draw.value,) if draw.flag == "--partition" else ()
    config = MissionConfig(load_scenario(), seed=draw.seed, method=draw.method, targets=10,
                           packet_error_rate=draw.packet_error_rate,
                           faults=fault_plan(fails, cuts))
    s = run_mission(config).summary
    return draw, bool(s["completed"]), int(s["duplicate_inspections"]), s["completion_time_s"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=4, help="seed of the draw (default 4)")
    parser.add_argument("--missions", type=int, default=150, help="missions (default 150)")
    parser.add_argument("--cut-min-s", type=float, default=60.0,
                        help="shortest cut, s (default 60)")
    parser.add_argument("--cut-max-s", type=float, default=900.0,
                        help="longest cut, s (default 900: the experiment's 15 minutes)")
    parser.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    args = parser.parse_args()
    if args.missions < 1 or args.workers < 1 or not 0 < args.cut_min_s <= args.cut_max_s:
        parser.error("--missions and --workers must be >= 1, 0 < --cut-min-s <= --cut-max-s")
    bad = 0
    todo = draws(args.seed, args.missions, args.cut_min_s, args.cut_max_s)
    with ProcessPoolExecutor(args.workers) as pool:
        for n, (draw, completed, duplicates, time_s) in enumerate(pool.map(run, todo), 1):
            if not completed or duplicates:
                bad += 1
                print(f"[{n}/{len(todo)}] completed={completed} duplicates={duplicates} "
                      f"time={time_s}: auvwm mission {draw.flags()}", flush=True)
            elif n % 25 == 0:
                print(f"[{n}/{len(todo)}] {bad} so far", flush=True)
    print(f"{bad} of {len(todo)} missions with a duplicate inspection or incomplete "
          f"(draw seed {args.seed}, cuts {args.cut_min_s:g}-{args.cut_max_s:g} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
