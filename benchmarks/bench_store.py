# Rule: a benchmark, not a test: it measures the world stores and prints the figures.
# Each measurement that needs a clean process (RSS, reopen) runs in its own child.
"""Store benchmark: write rate, latest/history latency, RSS, reopen time, kill -9 trials.

    .venv/bin/python benchmarks/bench_store.py            # full run (10^4 and 10^6 PVs)
    .venv/bin/python benchmarks/bench_store.py --quick    # 10^4 and 10^5, 5 crash trials
    .venv/bin/python benchmarks/bench_store.py --json     # one JSON object at the end

Stored PVs for the scale runs: N/100 Attributes x 100 values each (5 properties per
entity), written in time order in batches of ``--load-batch`` through ``add()``.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import random
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Any

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tests.store.crash_writer import run_trial  # noqa: E402
from wm_client.model import EntityRef, PropertyValue  # noqa: E402
from wm_server.store import DurableStore, MemoryStore, WorldStore, open_store  # noqa: E402

PROPS = ("position", "name", "status", "planRank", "currentTask")
VALUES_PER_ATTRIBUTE = 100


def rss_mb() -> float:
    """Resident set size of this process now, in MB (from /proc)."""
    for line in pathlib.Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def make_value(attribute: int, round_: int, seq: int) -> PropertyValue:
    """Value number ``round_`` of Attribute ``attribute`` (deterministic)."""
    entity = f"target/{attribute // len(PROPS)}"
    prop = PROPS[attribute % len(PROPS)]
    value: Any
    if prop == "position":
        value = (float(seq) * 0.01, round_ * 0.5, 20.0)
    elif prop == "name":
        value = f"n{seq}"
    elif prop == "status":
        value = ("idle", "transit", "inspecting")[seq % 3]
    elif prop == "planRank":
        value = seq
    else:
        value = EntityRef(f"task/{seq % 97}")
    return PropertyValue(entity, prop, value, float(round_), "sauv1", seq)


def values(total: int) -> list[PropertyValue]:
    """``total`` values: total/100 Attributes x 100 values, in time order."""
    attributes = max(1, total // VALUES_PER_ATTRIBUTE)
    out = []
    seq = 0
    for round_ in range(VALUES_PER_ATTRIBUTE):
        for attribute in range(attributes):
            seq += 1
            out.append(make_value(attribute, round_, seq))
    return out[:total]


def median_us(samples: list[float]) -> float:
    return statistics.median(samples) * 1e6


# -- child-process measurements -----------------------------------------------------

def child_write(kind: str, total: int, batch: int) -> dict[str, Any]:
    """Write rate of ``add()`` with ``batch`` values per call."""
    data = values(total)
    with tempfile.TemporaryDirectory() as tmp:
        store = open_store(None if kind == "memory" else pathlib.Path(tmp))
        started = time.perf_counter()
        for i in range(0, total, batch):
            store.add(data[i:i + batch])
        acked_s = time.perf_counter() - started
        if isinstance(store, DurableStore):
            store.index_now()  # sustained: until every value is in the RDF store
        elapsed = time.perf_counter() - started
        store.close()
    return {"kind": kind, "batch": batch, "values": total, "pv_per_s": total / elapsed,
            "acked_pv_per_s": total / acked_s}


def child_build(kind: str, total: int, data_dir: str, load_batch: int) -> dict[str, Any]:
    """Load ``total`` values, then time latest/history/SPARQL and record RSS."""
    data = values(total)
    store: WorldStore = MemoryStore() if kind == "memory" else DurableStore(
        pathlib.Path(data_dir))
    started = time.perf_counter()
    for i in range(0, total, load_batch):
        store.add(data[i:i + load_batch])
    if isinstance(store, DurableStore):
        store.index_now()  # the load counts until every value is in the RDF store
    load_s = time.perf_counter() - started
    del data
    out = {"kind": kind, "values": total, "load_s": load_s, "load_pv_per_s": total / load_s}
    out.update(measure_reads(store, total))
    out["rss_mb"] = rss_mb()
    started = time.perf_counter()
    out.update(measure_sparql(store, total))
    out["first_sparql_s"] = time.perf_counter() - started  # memory: builds the RDF mirror
    out["rss_after_sparql_mb"] = rss_mb()
    out["size_mb"] = store.size_bytes() / 1e6
    store.close()
    return out


def child_reopen(data_dir: str, total: int) -> dict[str, Any]:
    """Open an existing durable store in a fresh process: time, RSS, first reads."""
    before = rss_mb()
    started = time.perf_counter()
    store = DurableStore(pathlib.Path(data_dir))
    reopen_s = time.perf_counter() - started
    out = {"reopen_s": reopen_s, "rss_before_open_mb": before}
    started = time.perf_counter()
    out["count"] = store.count()
    out["count_first_call_s"] = time.perf_counter() - started
    out.update(measure_reads(store, total))
    out.update(measure_sparql(store, total))
    out["rss_after_reads_mb"] = rss_mb()
    started = time.perf_counter()
    scanned = sum(1 for _ in store.iter_all())
    out["iter_all_pv_per_s"] = scanned / (time.perf_counter() - started)
    store.close()
    return out


def measure_reads(store: WorldStore, total: int) -> dict[str, Any]:
    rng = random.Random(7)
    attributes = max(1, total // VALUES_PER_ATTRIBUTE)
    keys = [(f"target/{a // len(PROPS)}", PROPS[a % len(PROPS)])
            for a in (rng.randrange(attributes) for _ in range(2000))]
    latest = []
    for entity, prop in keys:
        t0 = time.perf_counter()
        found = store.latest(entity, prop)
        latest.append(time.perf_counter() - t0)
        assert found is not None
    history = []
    for entity, prop in keys[:200]:
        t0 = time.perf_counter()
        got = store.history(entity, prop, 10.0, 19.0)
        history.append(time.perf_counter() - t0)
        assert len(got) == 10, len(got)
    return {"latest_median_us": median_us(latest),
            "history_10_of_100_median_us": median_us(history)}


def measure_sparql(store: WorldStore, total: int) -> dict[str, Any]:
    rng = random.Random(8)
    attributes = max(1, total // VALUES_PER_ATTRIBUTE)
    keys = [(f"target/{a // len(PROPS)}", PROPS[a % len(PROPS)])
            for a in (rng.randrange(attributes) for _ in range(101))]
    sparql = []
    for entity, prop in keys:
        query = (f"SELECT ?v WHERE {{ ?a ont:aboutEntity <https://w3id.org/auvwm/id/{entity}> ;"
                 f" ont:aboutProperty ont:{prop} ; ont:latestValue ?pv . ?pv ont:hasValue ?v }}")
        t0 = time.perf_counter()
        rows = store.sparql(query)
        sparql.append(time.perf_counter() - t0)
        assert len(rows) == 1, rows
    return {"sparql_latest_link_median_us": median_us(sparql[1:])}


def run_child(*args: str) -> dict[str, Any]:
    """Run this file as a child for one measurement and return its JSON line."""
    proc = subprocess.run([sys.executable, __file__, "--child", *args], capture_output=True,
                          text=True, check=False, cwd=REPO)
    if proc.returncode != 0:
        raise RuntimeError(f"child {args} failed:\n{proc.stderr}")
    result: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    return result


# -- the benchmark -----------------------------------------------------------------

def crash_trials(trials: int, seed: int) -> dict[str, Any]:
    rng = random.Random(seed)
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for trial in range(trials):
            results.append(run_trial(pathlib.Path(tmp) / f"t{trial}", rng, max_acks=60))
    return {
        "trials": trials,
        "acked_batches_total": sum(r.acked_batches for r in results),
        "lost_acked_values": sum(r.lost_acked for r in results),
        "trials_with_partial_nodes": sum(1 for r in results if r.partial_nodes),
        "trials_with_wrong_latest": sum(1 for r in results if r.wrong_latest),
        "killed_while_writing": sum(1 for r in results if r.killed_while_running),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="10^4 and 10^5 PVs, 5 trials")
    parser.add_argument("--sizes", default=None, help="comma-separated PV counts")
    parser.add_argument("--trials", type=int, default=None, help="kill -9 trials")
    parser.add_argument("--load-batch", type=int, default=1000, help="PVs per add() at load")
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--json", action="store_true", help="print one JSON object at the end")
    parser.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        name, *rest = args.child
        if name == "write":
            result = child_write(rest[0], int(rest[1]), int(rest[2]))
        elif name == "build":
            result = child_build(rest[0], int(rest[1]), rest[2], int(rest[3]))
        else:
            result = child_reopen(rest[0], int(rest[1]))
        print(json.dumps(result))
        return 0

    sizes = ([int(s) for s in args.sizes.split(",")] if args.sizes
             else [10_000, 100_000] if args.quick else [10_000, 1_000_000])
    trials = args.trials if args.trials is not None else (5 if args.quick else 20)
    report: dict[str, Any] = {"write": [], "scale": [], "crash": None}

    print("== batch write rate (add() calls of N values) ==")
    for kind, total in (("memory", 100_000), ("durable", 20_000)):
        for batch in (1, 10, 100, 1000):
            n = min(total, 3_000) if (kind == "durable" and batch == 1) else total
            r = run_child("write", kind, str(n), str(batch))
            report["write"].append(r)
            print(f"  {kind:8s} batch {batch:5d}: {r['pv_per_s']:>10,.0f} PV/s sustained,"
                  f" {r['acked_pv_per_s']:>10,.0f} PV/s acked  ({n} PVs)")

    for total in sizes:
        print(f"== {total:,} stored PVs ({total // VALUES_PER_ATTRIBUTE:,} Attributes x "
              f"{VALUES_PER_ATTRIBUTE}) ==")
        with tempfile.TemporaryDirectory() as tmp:
            for kind in ("memory", "durable"):
                r = run_child("build", kind, str(total), str(pathlib.Path(tmp) / "db"),
                              str(args.load_batch))
                report["scale"].append(r)
                print(f"  {kind:8s} load {r['load_s']:7.1f} s ({r['load_pv_per_s']:,.0f} PV/s)"
                      f"  latest {r['latest_median_us']:6.2f} us"
                      f"  history(10 of 100) {r['history_10_of_100_median_us']:8.1f} us"
                      f"  SPARQL latest {r['sparql_latest_link_median_us']:8.1f} us"
                      f"  RSS {r['rss_mb']:6.0f} MB (after SPARQL {r['rss_after_sparql_mb']:.0f}"
                      f" MB, first query {r['first_sparql_s']:.2f} s)"
                      f"  disk {r['size_mb']:6.0f} MB")
            r = run_child("reopen", str(pathlib.Path(tmp) / "db"), str(total))
            r["values"] = total
            report["scale"].append({"kind": "durable-reopen", **r})
            print(f"  reopen   {r['reopen_s']:7.2f} s  count() {r['count_first_call_s']:.2f} s"
                  f"  latest {r['latest_median_us']:6.2f} us"
                  f"  history(10 of 100) {r['history_10_of_100_median_us']:8.1f} us"
                  f"  RSS after reads {r['rss_after_reads_mb']:6.0f} MB"
                  f"  iter_all {r['iter_all_pv_per_s']:,.0f} PV/s")

    print(f"== kill -9 during writes, {trials} trials ==")
    report["crash"] = crash_trials(trials, args.seed)
    c = report["crash"]
    print(f"  acked batches {c['acked_batches_total']}, lost acked values "
          f"{c['lost_acked_values']}, trials with partial PropertyValues "
          f"{c['trials_with_partial_nodes']}, with a wrong latest {c['trials_with_wrong_latest']}"
          f", killed while writing {c['killed_while_writing']}/{trials}")
    if args.json:
        print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
