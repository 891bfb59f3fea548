# Rule: a benchmark, not a test: it measures the hardened live server (a separate `auvwm
# server --auth --link` process on loopback, durable store in a temp dir) through
# ZenohClient and prints its figures: `latest` latency at 10^6 values idle / while the
# indexer runs / during a hostile query, the hostile query's time to cancellation, link
# slots missed meanwhile, the sustained assert rate per --durability, and the 30 s load
# test (4 clients at full rate + 1 hostile SPARQL client).
"""Hardening benchmark: latency isolation, cancellation, durability cost, load.

Run: ``.venv/bin/python benchmarks/bench_hardening.py [--total 1000000] [--json]``
"""

from __future__ import annotations

import argparse
import os
import random
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.conftest import _free_port
from tests.helpers.secrets import api_secrets, team_key_file
from tests.server.load_run import HOSTILE, link_stats, percentile_ms, run_load
from wm_client.api import RequestRejected
from wm_client.client import ZenohClient
from wm_client.credentials import Credentials, load_credentials
from wm_client.model import NewValue

REPO = Path(__file__).resolve().parents[1]
VEHICLE = "sauv1"
ENTITIES = 1000
TIME_SCALE = 10.0
HOSTILE_LIMIT_S = 10.0


class Server:
    """One `auvwm server --auth --link` process (mission time starts long ago, so the
    benchmark's timestamps are all in the past)."""

    def __init__(self, tmp: Path, durability: str, secrets: Path, sparql_timeout_s: float
                 ) -> None:
        key = team_key_file(tmp)
        self.endpoint = f"tcp/127.0.0.1:{_free_port()}"
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "auvwm.cli", "server", "--vehicle", VEHICLE,
             "--data-dir", str(tmp / f"data-{durability}"), "--listen", self.endpoint,
             "--auth", str(secrets / "api.auth"), "--durability", durability,
             "--link", "--team", f"{VEHICLE},iauv1", "--team-key-file", str(key),
             "--time-scale", str(TIME_SCALE), "--mission-start", str(time.time() - 1e6),
             "--max-request-bytes", str(8 * 1024 * 1024), "--log-level", "warning",
             "--sparql-timeout-s", str(sparql_timeout_s)],
            cwd=REPO, stdout=subprocess.DEVNULL, stderr=sys.stderr)

    def client(self, credentials: Credentials, timeout_s: float = 120.0) -> ZenohClient:
        deadline = time.monotonic() + 120.0
        while True:
            try:
                client = ZenohClient(self.endpoint, VEHICLE, timeout_s=timeout_s,
                                     credentials=credentials)
                client.stats()
                link_stats(self.endpoint, VEHICLE, credentials)
                return client
            except Exception:
                if time.monotonic() > deadline or self.proc.poll() is not None:
                    raise
                time.sleep(0.2)

    def stop(self) -> None:
        self.proc.terminate()
        self.proc.wait(30)


def fill(client: ZenohClient, target: int, batch: int, clock_s: list[float]) -> None:
    """Assert positions round-robin until the store holds ``target`` values."""
    have = int(client.stats()["values_stored"])
    while have < target:
        n = min(batch, target - have)
        values = []
        for i in range(n):
            clock_s[0] += 0.001
            k = (have + i) % ENTITIES
            values.append(NewValue(f"vehicle/v{k}", "position", (float(k), clock_s[0], 1.0),
                                   clock_s[0]))
        client.assert_values(values)
        have += n


def latest_samples(client: ZenohClient, rng: random.Random, keep_going: Any,
                   at_least: int = 2000, at_most: int = 20000) -> list[float]:
    """Latencies of ``latest`` calls while ``keep_going()`` (at least ``at_least``; it is
    asked every 50 calls)."""
    samples: list[float] = []
    going = True
    while len(samples) < at_most and (len(samples) < at_least or going):
        if len(samples) % 50 == 0:
            going = bool(keep_going())  # checked now and then: it may cost a request
        entity = f"vehicle/v{rng.randrange(ENTITIES)}"
        t0 = time.perf_counter()
        if client.latest(entity, "position") is None:
            raise RuntimeError(f"no latest value for {entity}")
        samples.append(time.perf_counter() - t0)
    return samples


def join_or_fail(thread: threading.Thread, timeout_s: float, what: str) -> None:
    """Join ``thread``; RuntimeError if it is still running after ``timeout_s`` (a hung
    server must fail the benchmark, not hang it)."""
    thread.join(timeout_s)
    if thread.is_alive():
        raise RuntimeError(f"{what} did not finish within {timeout_s:g} s")


def summary(samples: list[float]) -> dict[str, float]:
    return {"n": len(samples), "p50_ms": round(percentile_ms(samples, 0.5), 3),
            "p99_ms": round(percentile_ms(samples, 0.99), 3)}


def latency_phases(tmp: Path, secrets: Path, total: int) -> dict[str, Any]:
    planner = load_credentials(secrets / "planner.credentials")
    server = Server(tmp, "power", secrets, HOSTILE_LIMIT_S)
    out: dict[str, Any] = {}
    try:
        with server.client(planner) as client:
            client.assert_values([NewValue(f"vehicle/v{k}", "type", "SearchAUV", 0.0)
                                  for k in range(ENTITIES)])
            clock_s = [1.0]
            started = time.perf_counter()
            fill(client, total, 10_000, clock_s)
            client.sparql("ASK { ?s ?p ?o }")  # waits for the indexer to catch up
            out["fill_s"] = round(time.perf_counter() - started, 1)
            out["stored"] = int(client.stats()["values_stored"])
            rng = random.Random(1)

            def slots() -> tuple[int, int]:
                s = link_stats(server.endpoint, VEHICLE, planner)
                return int(s["slots"]), int(s["slots_missed"])

            s0 = slots()
            out["latest_idle"] = summary(latest_samples(client, rng, lambda: False, 3000))
            s1 = slots()
            out["latest_idle"]["slots"], out["latest_idle"]["slots_missed"] = (
                s1[0] - s0[0], s1[1] - s0[1])

            # While indexing: first with a writer adding 250,000 values, then, once it is
            # done, while the indexer works off the backlog on its own.
            done = threading.Event()

            def write() -> None:
                with server.client(planner) as writer:
                    fill(writer, out["stored"] + 250_000, 10_000, [clock_s[0] + 1e4])
                done.set()

            def backlog() -> int:
                return int(client.stats()["durability"]["backlog"])

            thread = threading.Thread(target=write)
            thread.start()
            while backlog() == 0 and not done.is_set():
                time.sleep(0.05)
            out["latest_while_writing_and_indexing"] = summary(
                latest_samples(client, rng, lambda: not done.is_set(), 500))
            join_or_fail(thread, 600.0, "the writer")
            out["backlog_when_writes_stopped"] = backlog()
            s2 = slots()
            out["latest_while_indexing"] = summary(
                latest_samples(client, rng, lambda: backlog() > 0, 500))
            out["latest_while_indexing"]["slots"], out["latest_while_indexing"][
                "slots_missed"] = slots()[0] - s2[0], slots()[1] - s2[1]
            out["slots_missed_while_writing"] = s2[1] - s1[1]
            client.sparql("ASK { ?s ?p ?o }")

            # During a hostile query (time limit HOSTILE_LIMIT_S).
            result: dict[str, Any] = {}

            def attack() -> None:
                with server.client(planner, timeout_s=60.0) as attacker:
                    t0 = time.perf_counter()
                    try:
                        attacker.sparql(HOSTILE)
                        result["outcome"] = "finished"
                    except RequestRejected as exc:
                        result["outcome"] = exc.code
                    result["elapsed_s"] = time.perf_counter() - t0

            s3 = slots()
            attacker = threading.Thread(target=attack)
            attacker.start()
            time.sleep(0.5)
            out["latest_during_hostile_query"] = summary(
                latest_samples(client, rng, attacker.is_alive, 1000))
            join_or_fail(attacker, 120.0, "the hostile client")
            s4 = slots()
            out["latest_during_hostile_query"]["slots"] = s4[0] - s3[0]
            out["latest_during_hostile_query"]["slots_missed"] = s4[1] - s3[1]
            out["hostile_query"] = {
                "time_limit_s": HOSTILE_LIMIT_S, "outcome": result.get("outcome"),
                "start_to_cancellation_s": round(result.get("elapsed_s", float("nan")), 3),
                "server_cancel_s": client.stats()["sparql"]["last_cancel_s"]}
    finally:
        server.stop()
    return out


LATENCY_GOAL_P99_MS = 2.0
GOAL_PHASES = ("latest_idle", "latest_while_indexing", "latest_during_hostile_query")


def latency_verdict(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Per goal phase: each run's p99, their median and range, runs within the goal, and
    PASS/FAIL on the median run."""
    verdict: dict[str, Any] = {}
    for phase in GOAL_PHASES:
        p99s = sorted(run[phase]["p99_ms"] for run in runs)
        median = statistics.median(p99s)
        verdict[phase] = {
            "p99_ms_per_run": p99s, "median_p99_ms": round(median, 3),
            "runs_within_goal": f"{sum(p <= LATENCY_GOAL_P99_MS for p in p99s)}/{len(p99s)}",
            "verdict": "PASS" if median <= LATENCY_GOAL_P99_MS else "FAIL"}
    return verdict


def assert_rates(tmp: Path, secrets: Path, seconds: float) -> dict[str, Any]:
    """Sustained assert rate (4 writers, batches of 1000, until indexed) and one writer's
    single-value assert latency, per --durability."""
    planner = load_credentials(secrets / "planner.credentials")
    out: dict[str, Any] = {}
    for mode in ("process", "power"):
        server = Server(tmp, mode, secrets, 2.0)
        try:
            with server.client(planner) as client:
                client.assert_values([NewValue(f"vehicle/v{k}", "type", "SearchAUV", 0.0)
                                      for k in range(ENTITIES)])
                single = []
                for i in range(300):
                    t0 = time.perf_counter()
                    client.assert_values([NewValue("vehicle/v0", "position", (i, 0.0, 1.0),
                                                   1.0 + i * 0.001)])
                    single.append(time.perf_counter() - t0)
                counts = [0] * 4
                stop = threading.Event()

                def writer(index: int, server: Server = server, stop: threading.Event = stop,
                           counts: list[int] = counts) -> None:
                    with server.client(planner) as own:
                        t = 10.0 + index
                        while not stop.is_set():
                            t += 0.001
                            own.assert_values([NewValue(f"vehicle/v{k}", "position",
                                                        (k, t, 1.0), t + k * 1e-6)
                                               for k in range(1000)])
                            counts[index] += 1000

                threads = [threading.Thread(target=writer, args=(i,)) for i in range(4)]
                started = time.perf_counter()
                for t in threads:
                    t.start()
                stop.wait(seconds)
                stop.set()
                for t in threads:
                    join_or_fail(t, 120.0, "a writer")
                acked_s = time.perf_counter() - started
                client.sparql("ASK { ?s ?p ?o }")
                sustained_s = time.perf_counter() - started
                stats = client.stats()["durability"]
                out[mode] = {
                    "single_assert_p50_ms": round(percentile_ms(single, 0.5), 3),
                    "single_assert_p99_ms": round(percentile_ms(single, 0.99), 3),
                    "acked_pv_per_s_4_writers": round(sum(counts) / acked_s),
                    "sustained_pv_per_s_4_writers": round(sum(counts) / sustained_s),
                    "group_commit": {k: v for k, v in stats.items() if k != "backlog"},
                }
        finally:
            server.stop()
    return out


def load_test(tmp: Path, secrets: Path, seconds: float) -> dict[str, Any]:
    planner = load_credentials(secrets / "planner.credentials")
    server = Server(tmp, "power", secrets, 2.0)
    try:
        server.client(planner).close()
        return run_load(server.endpoint, VEHICLE, duration_s=seconds, credentials=planner)
    finally:
        server.stop()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--total", type=int, default=1_000_000, help="values to pre-fill")
    parser.add_argument("--rate-s", type=float, default=15.0, help="seconds per rate run")
    parser.add_argument("--load-s", type=float, default=30.0, help="load test seconds")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--repeat", type=int, default=1,
                        help="latency runs, each on a fresh server (the verdict takes the "
                             "median run's p99: one run's p99 moves with this machine's noise)")
    parser.add_argument("--only", choices=("latency", "rates", "load"), action="append",
                        help="run only these parts (repeatable; default: all three)")
    args = parser.parse_args()
    results: dict[str, Any] = {"load_average_1min_before": round(os.getloadavg()[0], 2)}
    with tempfile.TemporaryDirectory(prefix="bench-hardening-") as tmp:
        secrets = api_secrets(Path(tmp) / "secrets")
        parts = args.only or ["latency", "rates", "load"]
        if "latency" in parts:
            runs = []
            for run in range(args.repeat):
                print(f"latency run {run + 1}/{args.repeat} ...", file=sys.stderr, flush=True)
                run_dir = Path(tmp) / f"run{run}"
                run_dir.mkdir()
                runs.append(latency_phases(run_dir, secrets, args.total))
                shutil.rmtree(run_dir)  # 10^6 values take a few hundred MB
            results["latency"] = runs[0] if len(runs) == 1 else runs
            results["latency_verdict"] = latency_verdict(runs)
        if "rates" in parts:
            results["assert_rates"] = assert_rates(Path(tmp), secrets, args.rate_s)
        if "load" in parts:
            results["load_test"] = load_test(Path(tmp), secrets, args.load_s)
    results["load_average_1min_after"] = round(os.getloadavg()[0], 2)
    results["cpu_count"] = os.cpu_count()
    if args.json:
        import json

        print(json.dumps(results))
    else:
        for section, value in results.items():
            print(f"{section}: {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
