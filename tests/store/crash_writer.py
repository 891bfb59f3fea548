# Rule: the crash-test harness. A child process writes deterministic batches to a
# DurableStore and prints "acked <i>" after each add() returns; the parent kill -9s it,
# reopens the store and checks every acked batch is there and no PropertyValue is partial.
"""Writer child and checker for the kill -9 test (also used by benchmarks/bench_store.py)."""

from __future__ import annotations

import os
import pathlib
import random
import signal
import subprocess
import sys
import time
from dataclasses import dataclass

from pyoxigraph import DefaultGraph, NamedNode, Store

from wm_client.model import EntityRef, PropertyValue
from wm_server.store import DurableStore
from wm_server.store import rdf_mapping as rdf

REPO = pathlib.Path(__file__).resolve().parents[2]
BATCH_SIZE = 20


def batch(index: int, size: int = BATCH_SIZE) -> list[PropertyValue]:
    """The ``index``-th batch the writer adds: a mix of every value type."""
    out: list[PropertyValue] = []
    for j in range(size):
        seq = index * size + j + 1
        entity = f"target/{seq % 37}"
        kind = seq % 5
        t = float(seq) * 0.5
        if kind == 0:
            out.append(PropertyValue(entity, "position", (seq * 0.1, -seq * 0.2, 3.0), t,
                                     "sauv1", seq))
        elif kind == 1:
            out.append(PropertyValue(entity, "name", f"n{seq}", t, "sauv1", seq))
        elif kind == 2:
            out.append(PropertyValue(entity, "detectedBy", EntityRef("vehicle/sauv1"), t,
                                     "sauv1", seq))
        elif kind == 3:
            out.append(PropertyValue(entity, "planRank", seq, t, "sauv1", seq))
        else:
            out.append(PropertyValue(entity, "type", "Target", t, "sauv1", seq))
    return out


def writer_main(data_dir: str, batches: int, hold_indexer: bool = False) -> None:
    """Write ``batches`` batches, acking each on stdout after add() returns.

    ``hold_indexer`` keeps the background indexer from ever running, so every acked
    batch exists only in the write-ahead log when the kill lands."""
    if hold_indexer:
        store = DurableStore(pathlib.Path(data_dir), max_backlog=10**9)
        store._indexer.lock.acquire()
    else:
        store = DurableStore(pathlib.Path(data_dir))
    start = store.max_seq("sauv1") // BATCH_SIZE
    for index in range(start, start + batches):
        store.add(batch(index))
        sys.stdout.write(f"acked {index}\n")
        sys.stdout.flush()
    store.close()


@dataclass(frozen=True, slots=True)
class CrashResult:
    """What one kill -9 trial found after reopening the store."""

    acked_batches: int
    stored_values: int
    lost_acked: int
    partial_nodes: int
    wrong_latest: int
    killed_while_running: bool


def run_trial(data_dir: pathlib.Path, rng: random.Random, *, max_acks: int = 40,
              timeout_s: float = 60.0, hold_indexer: bool = False) -> CrashResult:
    """Start a writer, kill -9 it after a random number of acks, reopen and check."""
    kill_after = rng.randint(1, max_acks)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    child = subprocess.Popen(
        [sys.executable, "-m", "tests.store.crash_writer", str(data_dir), "100000",
         "hold" if hold_indexer else "index"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO, env=env,
    )
    acked: list[int] = []
    deadline = time.monotonic() + timeout_s
    try:
        assert child.stdout is not None
        while len(acked) < kill_after and time.monotonic() < deadline:
            line = child.stdout.readline()
            if not line:
                break
            acked.append(int(line.split()[1]))
        running = child.poll() is None
        child.send_signal(signal.SIGKILL)
        # Acks already written to the pipe before the kill are acked writes too.
        rest, _err = child.communicate(timeout=timeout_s)
        acked.extend(int(line.split()[1]) for line in rest.splitlines() if line.strip())
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    if len(acked) < kill_after:
        raise RuntimeError(f"writer stopped after {len(acked)} acks, wanted {kill_after}")
    return check_store(data_dir, acked, running)


def check_store(data_dir: pathlib.Path, acked: list[int], running: bool) -> CrashResult:
    """Reopen (which replays the write-ahead log) and count lost acked values and wrong
    latests; after closing, count partial PropertyValue nodes in the RDF store itself."""
    store = DurableStore(data_dir)
    try:
        lost = 0
        for index in acked:
            for pv in batch(index):
                if not store.contains(pv.source, pv.seq):
                    lost += 1
        wrong = 0
        for entity in {f"target/{i}" for i in range(37)}:
            for prop in ("position", "name", "detectedBy", "planRank", "type"):
                hist = store.history(entity, prop)
                expected = max(hist, key=rdf.sort_key) if hist else None
                if store.latest(entity, prop) != expected:
                    wrong += 1
        count = store.count()
    finally:
        store.close()
    partial = _partial_nodes(data_dir / "rdf")
    return CrashResult(len(acked), count, lost, partial, wrong, running)


def _partial_nodes(rdf_dir: pathlib.Path) -> int:
    """Subjects carrying any PropertyValue predicate but not a complete PropertyValue."""
    raw = Store(str(rdf_dir))
    try:
        subjects: set[NamedNode] = set()
        for predicate in rdf.PV_PREDICATES:
            for quad in raw.quads_for_pattern(None, predicate, None, DefaultGraph()):
                if isinstance(quad.subject, NamedNode):
                    subjects.add(quad.subject)
        bad = 0
        for subject in subjects:
            quads = list(raw.quads_for_pattern(subject, None, None, DefaultGraph()))
            try:
                complete = rdf.pv_from_quads(subject, quads) is not None
            except ValueError:
                complete = False
            if not complete or len(quads) < rdf.PV_QUAD_COUNT:
                bad += 1
        return bad
    finally:
        del raw


if __name__ == "__main__":
    writer_main(sys.argv[1], int(sys.argv[2]), len(sys.argv) > 3 and sys.argv[3] == "hold")
