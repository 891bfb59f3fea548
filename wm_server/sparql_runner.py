# Rule: SPARQL runs where it can be stopped. pyoxigraph cannot be interrupted inside a
# query, so every query of the live server runs in a worker process (wm_server.sparql_child)
# against a read-only snapshot of the store; a query past its time limit gets the worker
# killed (and a fresh one started) and its client a `query_timeout` reply. Queries are
# checked (SERVICE, updates, length) before any process sees them. One caller at a time:
# the server's query lane.
"""SparqlRunner: time- and size-bounded SPARQL in a killable worker process."""

from __future__ import annotations

import contextlib
import logging
import os
import select
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import IO, Any

import msgpack

from wm_client.model import InvalidKnowledge
from wm_server.sparql_child import CHILD_NICE, FRAME
from wm_server.store.background_cpus import pin_process
from wm_server.store.durable import DurableStore
from wm_server.store.sparql import MAX_RESULT_BYTES, MAX_ROWS, check_query

LOG = logging.getLogger("wm_server.sparql_runner")
DEFAULT_TIMEOUT_S = 2.0
DEFAULT_MEMORY_BYTES = 2 * 1024**3
_STARTUP_S = 30.0
_MAX_REPLY_BYTES = MAX_RESULT_BYTES + (1 << 20)


class QueryTimeout(InvalidKnowledge):
    """A SPARQL query ran past its time limit and was cancelled."""

    code = "query_timeout"


_START_CHILD_AT_LOW_PRIORITY = (
    "import os, runpy\n"
    f"os.setpriority(os.PRIO_PROCESS, 0, max(os.getpriority(os.PRIO_PROCESS, 0), {CHILD_NICE}))\n"
    "runpy.run_module('wm_server.sparql_child', run_name='__main__', alter_sys=True)\n")
"""The child's command: lowered before the interpreter imports pyoxigraph and opens the
snapshot, so that starting a replacement worker competes with no request thread."""


class _Worker:
    """One child process and the pipes to it."""

    def __init__(self, memory_bytes: int) -> None:
        self.started = time.monotonic()
        self.proc = subprocess.Popen(
            [sys.executable, "-c", _START_CHILD_AT_LOW_PRIORITY, "--memory-bytes",
             str(memory_bytes)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, start_new_session=True,
        )
        self.ready = False
        self.isolated = False
        self.snapshot: Path | None = None

    @property
    def stdin(self) -> IO[bytes]:
        assert self.proc.stdin is not None
        return self.proc.stdin

    def read_frame(self, deadline: float) -> Any:
        """The next frame, or None if the deadline passes or the worker dies first."""
        assert self.proc.stdout is not None
        fd = self.proc.stdout.fileno()
        head = _read_exactly(fd, FRAME.size, deadline)
        if head is None:
            return None
        (size,) = FRAME.unpack(head)
        if size > _MAX_REPLY_BYTES:
            raise RuntimeError(f"the SPARQL worker sent a {size}-byte frame")
        body = _read_exactly(fd, size, deadline)
        return None if body is None else msgpack.unpackb(body, raw=False)

    def kill(self) -> None:
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait()
        for stream in (self.proc.stdin, self.proc.stdout):
            if stream is not None:
                stream.close()


def _read_exactly(fd: int, size: int, deadline: float) -> bytes | None:
    chunks: list[bytes] = []
    missing = size
    while missing:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return None
        readable, _, _ = select.select([fd], [], [], remaining)
        if not readable:
            return None
        chunk = os.read(fd, min(missing, 1 << 20))
        if not chunk:
            return None  # the worker died
        chunks.append(chunk)
        missing -= len(chunk)
    return b"".join(chunks)


class SparqlRunner:
    """Runs SPARQL SELECT/ASK queries of ``store`` in a worker process.

    Each query sees a snapshot (``DurableStore.snapshot``) made under ``snapshot_root``
    when the store has changed since the last one, so it sees every value acked before
    it arrived. A query is cancelled after ``timeout_s`` wall seconds (QueryTimeout) and
    refused past ``max_rows`` solutions or ``max_result_bytes`` (InvalidKnowledge); the
    worker may use ``memory_bytes`` of address space and runs on ``cpus`` (None: every
    CPU; see ``store/background_cpus.py``).
    """

    def __init__(
        self, store: DurableStore, snapshot_root: Path, *, timeout_s: float = DEFAULT_TIMEOUT_S,
        max_rows: int = MAX_ROWS, max_result_bytes: int = MAX_RESULT_BYTES,
        memory_bytes: int = DEFAULT_MEMORY_BYTES, cpus: frozenset[int] | None = None,
    ) -> None:
        if not timeout_s > 0:
            raise ValueError(f"the SPARQL time limit must be positive, got {timeout_s}")
        self.store = store
        self.root = snapshot_root
        self.timeout_s = float(timeout_s)
        self.max_rows = max_rows
        self.max_result_bytes = max_result_bytes
        self.memory_bytes = memory_bytes
        self.cpus = cpus
        shutil.rmtree(self.root, ignore_errors=True)  # snapshots of a previous run
        self.root.mkdir(parents=True)
        self._lock = threading.Lock()
        self._worker: _Worker | None = None
        self._closing = False
        self._snapshot: Path | None = None
        self._snapshot_version = -1
        self._snapshots_made = 0
        self.counters: dict[str, int] = {
            "queries": 0, "refused": 0, "timeouts": 0, "failed": 0, "workers_started": 0,
            "snapshots": 0,
        }
        self.last_cancel_s: float | None = None
        """Wall seconds from the start of the last cancelled query to the worker's death."""

    def start(self) -> None:
        """Start a worker now, so the first query does not wait for one."""
        with self._lock:
            self._spawn()

    def stats(self) -> dict[str, Any]:
        """Counters, the time limit and whether the worker runs without network access."""
        worker = self._worker
        return {**self.counters, "timeout_s": self.timeout_s,
                "worker_isolated": None if worker is None or not worker.ready
                else worker.isolated, "last_cancel_s": self.last_cancel_s}

    def run(self, query: str, local: bytes | None = None) -> list[dict[str, Any]]:
        """The rows of ``query``; InvalidKnowledge (QueryTimeout) if refused or cancelled.
        With ``local`` (the local graph as N-Quads) the query runs over that alone, under
        the same bounds."""
        try:
            check_query(query)
        except ValueError as exc:
            self.counters["refused"] += 1
            raise InvalidKnowledge(f"SPARQL query refused: {exc}") from None
        with self._lock:
            self.counters["queries"] += 1
            snapshot = None if local is not None else self._fresh_snapshot()
            worker = self._ready_worker()
            started = time.monotonic()
            request = {"snapshot": None if snapshot is None else str(snapshot), "local": local,
                       "query": query, "max_rows": self.max_rows,
                       "max_result_bytes": self.max_result_bytes}
            data = msgpack.packb(request, use_bin_type=True)
            try:
                worker.stdin.write(FRAME.pack(len(data)) + data)
                worker.stdin.flush()
                reply = worker.read_frame(started + self.timeout_s)
            except (OSError, RuntimeError, ValueError) as exc:
                LOG.warning("sparql_worker_failed", extra={"error": str(exc)})
                reply = None
            if reply is None and self._closing:
                raise InvalidKnowledge("SPARQL query cancelled: the server is stopping")
            if reply is None:
                timed_out = time.monotonic() - started >= self.timeout_s
                self._replace_worker()
                if timed_out:
                    self.counters["timeouts"] += 1
                    self.last_cancel_s = time.monotonic() - started
                    raise QueryTimeout(
                        f"SPARQL query cancelled after {self.timeout_s:g} s (the time limit); "
                        "narrow it or add a LIMIT")
                self.counters["failed"] += 1
                raise InvalidKnowledge("SPARQL query refused: the query worker died "
                                       "(it probably needed more memory than allowed)")
            if snapshot is not None:
                worker.snapshot = snapshot
                self._drop_old_snapshots()
        if not reply.get("ok"):
            raise InvalidKnowledge(f"SPARQL query refused: {reply.get('error')}")
        rows: list[dict[str, Any]] = reply["rows"]
        return rows

    def close(self) -> None:
        """Stop the worker (a query under way is killed, not waited for) and delete the
        snapshots."""
        self._closing = True
        running = self._worker
        if running is not None and running.proc.poll() is None:
            # run() holds the lock while it waits for the reply: killing first makes that
            # wait end at once (EOF) instead of at the query's time limit
            with contextlib.suppress(ProcessLookupError):
                os.killpg(running.proc.pid, signal.SIGKILL)
        with self._lock:
            if self._worker is not None:
                self._worker.kill()
                self._worker = None
        shutil.rmtree(self.root, ignore_errors=True)

    # --- internals (self._lock held) -----------------------------------------------------
    def _spawn(self) -> _Worker:
        if self._worker is None:
            self._worker = _Worker(self.memory_bytes)
            self.counters["workers_started"] += 1
        return self._worker

    def _ready_worker(self) -> _Worker:
        worker = self._spawn()
        if not worker.ready:
            hello = worker.read_frame(time.monotonic() + _STARTUP_S)
            if not isinstance(hello, dict) or not hello.get("ready"):
                if self._closing:
                    raise InvalidKnowledge("SPARQL query cancelled: the server is stopping")
                self._replace_worker()
                raise RuntimeError("the SPARQL worker process did not start")
            worker.ready = True
            if self.cpus is not None:  # pinned once started: a query may be waiting for
                pin_process(worker.proc.pid, self.cpus)  # its start-up (at low priority)
            worker.isolated = bool(hello.get("isolated"))
            if not worker.isolated:
                LOG.warning("sparql_worker_not_isolated", extra={
                    "note": "no network namespace here; SERVICE is still refused before a "
                            "query runs"})
        return worker

    def _replace_worker(self) -> None:
        if self._worker is not None:
            self._worker.kill()
            self._worker = None
        self._spawn()  # warm for the next query
        self._drop_old_snapshots()

    def _fresh_snapshot(self) -> Path:
        version = self.store.version()
        if self._snapshot is not None and version == self._snapshot_version:
            return self._snapshot
        self._snapshots_made += 1
        target = self.root / f"snapshot-{self._snapshots_made}"
        self._snapshot_version = self.store.snapshot(target)
        self._snapshot = target
        self.counters["snapshots"] += 1
        return target

    def _drop_old_snapshots(self) -> None:
        keep = {self._snapshot}
        if self._worker is not None and self._worker.snapshot is not None:
            keep.add(self._worker.snapshot)
        for path in self.root.iterdir():
            if path not in keep:
                shutil.rmtree(path, ignore_errors=True)
