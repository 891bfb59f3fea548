# Rule: the store's background work really runs off the CPU left to requests: the indexer
# thread, RocksDB's threads and the SPARQL worker are checked through the kernel's own
# view (/proc, sched_getaffinity), not through what the code says it did. Bad CPU lists
# are refused with a message naming the problem. Needs two CPUs for the pinning checks.
"""Background CPU set: parsing, choosing, and pinning of real threads and processes."""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from tests.helpers.waiting import wait_for
from wm_client.model import PropertyValue
from wm_server.sparql_runner import SparqlRunner
from wm_server.store import DurableStore
from wm_server.store.background_cpus import (
    StoreThreadPinner,
    allowed_cpus,
    choose_background_cpus,
    parse_cpu_list,
)

REPO = Path(__file__).resolve().parents[2]
TWO_CPUS = pytest.mark.skipif(len(allowed_cpus()) < 2, reason="needs two CPUs to pin to one")
_PR_SET_NAME = 15


def cpus_of(tid: int) -> frozenset[int]:
    return frozenset(os.sched_getaffinity(tid))


def rocksdb_threads() -> list[int]:
    out = []
    for entry in Path("/proc/self/task").iterdir():
        try:
            if (entry / "comm").read_text().startswith("rocksdb:"):
                out.append(int(entry.name))
        except OSError:
            continue
    return out


def test_cpu_lists_parse_and_junk_is_refused() -> None:
    assert parse_cpu_list("1") == frozenset({1})
    assert parse_cpu_list("0,2-4") == {0, 2, 3, 4}
    assert parse_cpu_list(" 3 , 1 ") == {1, 3}
    for junk in ("", ",", "a", "-1", "1-", "4-2", "1;2", "1.5", "0x1", "1--2"):
        with pytest.raises(ValueError):
            parse_cpu_list(junk)


def test_auto_leaves_the_lowest_cpu_to_requests() -> None:
    assert choose_background_cpus("auto", frozenset({0, 1})) == frozenset({1})
    assert choose_background_cpus("auto", frozenset({2, 5, 7})) == frozenset({5, 7})
    assert choose_background_cpus("auto", frozenset({3})) is None  # nothing to leave out
    assert choose_background_cpus("all", frozenset({0, 1})) is None


def test_a_list_must_be_available_and_leave_a_cpu_out() -> None:
    assert choose_background_cpus("1-2", frozenset({0, 1, 2})) == frozenset({1, 2})
    with pytest.raises(ValueError, match=r"\[7\] are not available"):
        choose_background_cpus("1,7", frozenset({0, 1}))
    with pytest.raises(ValueError, match="leave no CPU for requests"):
        choose_background_cpus("0-1", frozenset({0, 1}))


@TWO_CPUS
def test_the_pinner_moves_store_threads_and_nothing_else() -> None:
    target = frozenset(sorted(allowed_cpus())[1:])
    libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
    ready = threading.Barrier(3)
    done = threading.Event()
    tids: dict[str, int] = {}

    def named(name: str) -> None:
        libc.prctl(_PR_SET_NAME, name.encode(), 0, 0, 0)
        tids[name] = threading.get_native_id()
        ready.wait()
        done.wait(30)

    threads = [threading.Thread(target=named, args=(n,)) for n in ("rocksdb:low", "planner")]
    for thread in threads:
        thread.start()
    ready.wait()
    try:
        pinner = StoreThreadPinner(target)
        assert pinner.pin_new() >= 1
        assert cpus_of(tids["rocksdb:low"]) == target
        assert cpus_of(tids["planner"]) == allowed_cpus()
        assert pinner.pin_new() == 0  # already pinned
    finally:
        done.set()
        for thread in threads:
            thread.join()


def test_a_missing_task_dir_pins_nothing(tmp_path: Path) -> None:
    assert StoreThreadPinner(frozenset({0}), tmp_path / "gone").pin_new() == 0


def pv(i: int) -> PropertyValue:
    return PropertyValue(f"vehicle/v{i % 50}", "position", (float(i), 0.0, 1.0), float(i),
                         "sauv1", i + 1)


@TWO_CPUS
def test_the_indexer_and_rocksdb_run_only_on_the_background_cpus(tmp_path: Path) -> None:
    target = frozenset(sorted(allowed_cpus())[1:])
    for tid in rocksdb_threads():  # RocksDB's pool is per process: undo earlier tests
        os.sched_setaffinity(tid, allowed_cpus())
    store = DurableStore(tmp_path / "store", background_cpus=target)
    try:
        store.add([pv(i) for i in range(5000)])
        wait_for(lambda: store.backlog() == 0, 30.0, "the indexer to take the batch")
        store.add([pv(i) for i in range(5000, 6000)])
        store.flush()
        indexer = store._thread
        assert indexer is not None and indexer.native_id is not None
        assert cpus_of(indexer.native_id) == target
        on_rocksdb = rocksdb_threads()
        assert on_rocksdb, "RocksDB started no background thread"
        assert all(cpus_of(tid) == target for tid in on_rocksdb)
        assert cpus_of(threading.get_native_id()) == allowed_cpus()  # the caller is untouched
        stats = store.background_stats()
        assert stats["cpus"] == sorted(target) and stats["store_threads_pinned"] >= 1
    finally:
        store.close()


def test_without_a_set_nothing_is_pinned(tmp_path: Path) -> None:
    store = DurableStore(tmp_path / "store")
    try:
        store.add([pv(i) for i in range(100)])
        store.flush()
        assert store.background_stats() == {"cpus": None, "store_threads_pinned": 0}
    finally:
        store.close()


@TWO_CPUS
def test_the_sparql_worker_runs_on_the_background_cpus(tmp_path: Path) -> None:
    target = frozenset(sorted(allowed_cpus())[1:])
    store = DurableStore(tmp_path / "store", background=False)
    runner = SparqlRunner(store, tmp_path / "snapshots", cpus=target)
    try:
        store.add([pv(i) for i in range(10)])
        assert runner.run("ASK { ?s ?p ?o }")
        worker = runner._worker
        assert worker is not None
        assert cpus_of(worker.proc.pid) == target
        for task in Path(f"/proc/{worker.proc.pid}/task").iterdir():  # its threads too
            assert cpus_of(int(task.name)) == target
    finally:
        runner.close()
        store.close()


@pytest.mark.parametrize("spec, words", [
    ("0-4095", "not available"), ("banana", "not a CPU list"), ("3-1", "reversed")])
def test_the_server_refuses_a_bad_cpu_list_with_a_usage_error(spec: str, words: str,
                                                              tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "auvwm.cli", "server", "--vehicle", "sauv1", "--data-dir",
         str(tmp_path / "d"), "--background-cpus", spec], cwd=REPO, capture_output=True,
        text=True, timeout=60)
    assert result.returncode == 2
    assert "--background-cpus" in result.stderr and words in result.stderr
    assert not (tmp_path / "d").exists()
