# Rule: attacks on the SPARQL entry, against the real worker process: a query that would
# run for minutes is cancelled at its time limit, SERVICE never opens a connection, and a
# result is bounded in rows and bytes. The previous main ran every one of them in the
# server's own process, where nothing could stop it.
"""SparqlRunner: killable, bounded queries over fresh snapshots of the durable store."""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.helpers.waiting import wait_for
from wm_client.model import InvalidKnowledge, PropertyValue
from wm_server.sparql_child import CHILD_NICE
from wm_server.sparql_runner import QueryTimeout, SparqlRunner
from wm_server.store import DurableStore

VALUES = " ".join(str(i) for i in range(100))
HOSTILE = ("SELECT (COUNT(*) AS ?n) WHERE { " + " ".join(
    f"VALUES ?{v} {{ {VALUES} }}" for v in "abcde") + " }")  # 10^10 solutions to count


def pv(i: int, prop: str = "name", value: str | None = None) -> PropertyValue:
    return PropertyValue(f"target/{i}", prop, f"t{i}" if value is None else value,
                         float(i), "sauv1", i + 1)


@pytest.fixture
def store(tmp_path: Path) -> Iterator[DurableStore]:
    s = DurableStore(tmp_path / "store", background=False)
    s.add([pv(i, "type", "Target") for i in range(50)])
    yield s
    s.close()


@pytest.fixture
def runner(store: DurableStore, tmp_path: Path) -> Iterator[SparqlRunner]:
    r = SparqlRunner(store, tmp_path / "store" / "snapshots", timeout_s=1.0, max_rows=1000,
                     max_result_bytes=64 * 1024)
    r.start()
    yield r
    r.close()


def test_a_hostile_query_is_cancelled_at_its_time_limit(runner: SparqlRunner) -> None:
    started = time.monotonic()
    with pytest.raises(QueryTimeout, match="cancelled after 1 s"):
        runner.run(HOSTILE)
    assert time.monotonic() - started < 1.0 + 2.0
    assert runner.stats()["timeouts"] == 1 and runner.last_cancel_s is not None
    rows = runner.run("SELECT (COUNT(?s) AS ?n) WHERE { ?s a ont:Target }")  # a new worker
    assert rows == [{"n": 50}] and runner.stats()["workers_started"] == 2


@pytest.mark.timeout(60)
def test_service_never_opens_a_connection(runner: SparqlRunner) -> None:
    with socket.socket() as listener:
        listener.bind(("127.0.0.1", 0))
        listener.listen(4)
        listener.settimeout(0.5)
        port = listener.getsockname()[1]
        url = f"http://127.0.0.1:{port}/x"
        for query in (f"SELECT * WHERE {{ SERVICE <{url}> {{ ?s ?p ?o }} }}",
                      f"SELECT * WHERE {{ \\u0053ERVICE <{url}> {{ ?s ?p ?o }} }}",
                      f"SELECT * WHERE {{ ?s ?p 1SERVICE <{url}> {{}} }}"):
            with pytest.raises(InvalidKnowledge, match="SERVICE is not allowed"):
                runner.run(query)
        with pytest.raises(TimeoutError):
            listener.accept()
    assert runner.stats()["refused"] == 3 and runner.stats()["queries"] == 0


def test_updates_are_refused_before_they_run(runner: SparqlRunner) -> None:
    for query in ("LOAD <http://127.0.0.1:9/x>", "CLEAR ALL",
                  "PREFIX ont: <x:> INSERT DATA { <a:b> <a:c> <a:d> }"):
        with pytest.raises(InvalidKnowledge, match="updates are not allowed"):
            runner.run(query)


def test_results_are_bounded_in_rows_and_bytes(runner: SparqlRunner, store: DurableStore
                                              ) -> None:
    with pytest.raises(InvalidKnowledge, match="more than 1000 solutions"):
        runner.run(f"SELECT ?a ?b WHERE {{ VALUES ?a {{ {VALUES} }} VALUES ?b {{ {VALUES} }} }}")
    store.add([pv(100 + i, "name", "x" * 4000) for i in range(20)])
    with pytest.raises(InvalidKnowledge, match="bytes; add a LIMIT"):
        runner.run("SELECT ?n WHERE { ?pv ont:hasValue ?n . FILTER(STRLEN(?n) > 100) }")


def test_each_query_sees_every_value_acked_before_it(runner: SparqlRunner,
                                                    store: DurableStore) -> None:
    count = "SELECT (COUNT(?pv) AS ?n) WHERE { ?pv ont:ofAttribute ?a }"
    assert runner.run(count) == [{"n": 50}]
    store.add([pv(200, "type", "Target")])
    assert runner.run(count) == [{"n": 51}]
    assert runner.run(count) == [{"n": 51}] and runner.stats()["snapshots"] == 2


def test_the_worker_gives_up_network_access_where_the_kernel_allows(
        runner: SparqlRunner) -> None:
    runner.run("ASK { ?s ?p ?o }")
    isolated = runner.stats()["worker_isolated"]
    assert isinstance(isolated, bool)
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        can_unshare = libc.geteuid() == 0
    except OSError:
        can_unshare = False
    if can_unshare:
        assert isolated is True


def test_a_busy_worker_dies_with_its_server(tmp_path: Path) -> None:
    """A server killed (kill -9) while its worker runs a hostile query leaves no worker
    behind: the worker asked the kernel for SIGKILL on its parent's death. (Orphans that
    kept counting 10^10 solutions for hours were seen before this.)"""
    import os
    import signal
    import subprocess
    import sys

    from pyoxigraph import Store

    from tests.helpers.waiting import wait_for

    snapshot = tmp_path / "snapshot"
    del_me = Store(str(snapshot))
    del del_me
    server = subprocess.Popen(
        [sys.executable, "-c",
         "import sys, time\n"
         "from wm_server.sparql_runner import _Worker\n"
         "from wm_server.sparql_child import FRAME\n"
         "import msgpack\n"
         "w = _Worker(0)\n"
         "w.read_frame(time.monotonic() + 30)\n"
         f"q = msgpack.packb({{'snapshot': sys.argv[1], 'query': {HOSTILE!r},"
         " 'max_rows': 10, 'max_result_bytes': 1000})\n"
         "w.stdin.write(FRAME.pack(len(q)) + q); w.stdin.flush()\n"
         "print(w.proc.pid, flush=True)\n"
         "time.sleep(60)\n", str(snapshot)],
        stdout=subprocess.PIPE, text=True)
    assert server.stdout is not None
    worker_pid = int(server.stdout.readline())

    def cpu_ticks() -> int:
        with open(f"/proc/{worker_pid}/stat") as fh:
            return int(fh.read().rsplit(")", 1)[1].split()[11])  # utime

    wait_for(lambda: cpu_ticks() > 20, 30.0, "the worker to be busy in the hostile query")
    os.kill(server.pid, signal.SIGKILL)
    server.wait()

    def worker_gone() -> bool:
        try:
            os.kill(worker_pid, 0)
        except ProcessLookupError:
            return True
        with open(f"/proc/{worker_pid}/stat") as fh:  # a zombie awaiting its reaper is gone
            return fh.read().split()[2] == "Z"

    wait_for(worker_gone, 10.0, f"worker {worker_pid} to die with its server")


def test_a_query_naming_the_local_graph_is_bounded_too(store: DurableStore,
                                                      runner: SparqlRunner) -> None:
    # naming id:local (even in a comment) once ran the query in the server itself, with
    # no time limit: the hostile query must still be cancelled in the worker
    from wm_client.clock import ManualClock
    from wm_server.service import WorldModelService

    service = WorldModelService("sauv1", store, clock=ManualClock(0.0))
    service.sparql_runner = runner
    started = time.monotonic()
    with pytest.raises(QueryTimeout):
        service.sparql(HOSTILE + " # id:local")
    assert time.monotonic() - started < 1.0 + 2.0
    # and a real local-graph query still answers from this vehicle's own view
    assert service.sparql("SELECT ?v WHERE { GRAPH id:local { ?v a ont:PeerView } }") == []


def test_close_kills_a_query_under_way_instead_of_waiting_for_its_limit(
        store: DurableStore, tmp_path: Path) -> None:
    import threading

    slow = SparqlRunner(store, tmp_path / "slow-snapshots", timeout_s=30.0)
    slow.start()
    errors: list[BaseException] = []

    def query() -> None:
        try:
            slow.run(HOSTILE)
        except InvalidKnowledge as exc:
            errors.append(exc)

    thread = threading.Thread(target=query)
    thread.start()
    # the query is under way (it never finishes by itself) once the runner counted it
    wait_for(lambda: slow.stats()["queries"] == 1, 10.0, "the query to start")
    started = time.monotonic()
    slow.close()
    thread.join(10.0)
    assert time.monotonic() - started < 5.0  # not the 30 s time limit
    assert not thread.is_alive() and errors


def test_the_worker_runs_at_low_priority_from_its_start(runner: SparqlRunner) -> None:
    # Lowered before its interpreter imports anything: a replacement worker starting after
    # a cancelled query must not compete with request threads while it loads pyoxigraph.
    runner.run("ASK { ?s ?p ?o }")
    worker = runner._worker
    assert worker is not None
    assert os.getpriority(os.PRIO_PROCESS, worker.proc.pid) >= CHILD_NICE
    with open(f"/proc/{worker.proc.pid}/cmdline", "rb") as handle:
        argv = handle.read().split(b"\0")
    assert argv[1] == b"-c" and argv[2].index(b"setpriority") < argv[2].index(b"run_module")
