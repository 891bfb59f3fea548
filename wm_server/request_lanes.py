# Rule: requests wait in lanes, never on each other across lanes. Each op belongs to one
# lane (cheap ops, slow reads, SPARQL), each lane has its own worker threads and a queue
# bounded both in requests and in payload bytes; a request that does not fit is answered
# `busy` at once, and a payload over the request limit is answered `bad_request` before
# it is copied out of Zenoh. Zenoh callbacks only queue, except for a lane without
# threads: its one op (`latest`, a lock-free look-up) is answered in the callback itself.
# Replies never raise.
"""Request lanes of the ``auvwm server`` daemon: bounded queues with their own workers."""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

from wm_client.wire import error_reply

LOG = logging.getLogger("wm_server.request_lanes")
Handler = Callable[[str, bytes], bytes]
"""Runs one request (op, payload) and returns its reply; must never raise."""


class Query(Protocol):
    """What a lane needs of a query (``wm_client.transport.Query`` is one)."""

    payload: bytes
    payload_bytes: int

    def reply(self, data: bytes) -> None:
        """Answer the query."""
        ...

    def drop(self) -> None:
        """Finish the query without an answer."""
        ...


@dataclass(frozen=True, slots=True)
class LaneSpec:
    """A lane's ops, worker threads and queue bounds. A lane with no threads answers in
    the Zenoh callback; its ``max_queued_bytes`` is then the largest payload it decodes
    there (a bigger one is refused unread, so it cannot hold that thread up)."""

    name: str
    ops: tuple[str, ...]
    threads: int
    max_queued: int
    max_queued_bytes: int


LANES: tuple[LaneSpec, ...] = (
    # No threads: answered on the Zenoh thread that received it, with no hand-over to a
    # worker. Only for an op that never blocks and costs microseconds (a dict lookup);
    # a valid `latest` request is under 300 bytes (ids are at most 97 characters).
    LaneSpec("inline", ("latest",), 0, 0, 4096),
    # Several threads: an assert waiting for its fsync must not hold up a `latest`.
    LaneSpec("fast", ("assert", "stats", "interest", "liveness", "backlog"), 4, 1000,
             64 * 1024 * 1024),
    LaneSpec("slow", ("history", "entities"), 1, 100, 4 * 1024 * 1024),
    LaneSpec("query", ("sparql",), 1, 16, 1024 * 1024),
)
"""The daemon's lanes: a slow read or a hostile SPARQL query only ever delays its own lane."""


class Lane:
    """One queue and its worker threads."""

    def __init__(self, spec: LaneSpec, handler: Handler) -> None:
        self.spec = spec
        self._handler = handler
        self._queue: queue.Queue[tuple[str, Query] | None] = queue.Queue()
        self._lock = threading.Lock()
        self._queued = 0
        self._queued_bytes = 0
        self.counters: dict[str, int] = {"served": 0, "busy": 0, "max_queued_bytes_seen": 0}
        self._threads = [
            threading.Thread(target=self._loop, name=f"wm-{spec.name}-{i}", daemon=True)
            for i in range(spec.threads)
        ]

    def start(self) -> None:
        """Start the worker threads."""
        for thread in self._threads:
            thread.start()

    def submit(self, op: str, query: Query) -> None:
        """Queue ``query`` if it fits (called on a Zenoh thread; never blocks); a lane
        with no threads answers it here instead."""
        if not self._threads:
            if query.payload_bytes > self.spec.max_queued_bytes:
                _answer(query, error_reply(
                    "bad_request", f"a {op} request is at most {self.spec.max_queued_bytes} "
                    f"bytes, got {query.payload_bytes}"))
                return
            _answer(query, self._handler(op, query.payload))
            with self._lock:
                self.counters["served"] += 1
            return
        size = len(query.payload)
        with self._lock:
            fits = (self._queued < self.spec.max_queued
                    and self._queued_bytes + size <= self.spec.max_queued_bytes)
            if fits:
                self._queued += 1
                self._queued_bytes += size
                self.counters["max_queued_bytes_seen"] = max(
                    self.counters["max_queued_bytes_seen"], self._queued_bytes)
            else:
                self.counters["busy"] += 1
        if not fits:
            _answer(query, error_reply(
                "busy", f"server busy: the {self.spec.name} lane holds {self._queued} requests "
                f"({self._queued_bytes} bytes); retry later"))
            return
        self._queue.put((op, query))

    def stats(self) -> dict[str, Any]:
        """Queue depth now and counters."""
        with self._lock:
            return {"queued": self._queued, "queued_bytes": self._queued_bytes,
                    **self.counters}

    def stop(self, deadline: float) -> None:
        """Let the workers finish their current request (until ``deadline``) and exit."""
        for _ in self._threads:
            self._queue.put(None)
        for thread in self._threads:
            if thread.ident is not None:  # a start-up that failed never started them
                thread.join(max(0.0, deadline - time.monotonic()))

    def _loop(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            op, query = item
            with self._lock:
                self._queued -= 1
                self._queued_bytes -= len(query.payload)
            started = time.perf_counter()
            reply = self._handler(op, query.payload)
            _answer(query, reply)
            with self._lock:
                self.counters["served"] += 1
            LOG.debug("served", extra={"op": op, "lane": self.spec.name,
                                       "duration_s": round(time.perf_counter() - started, 6)})


def _answer(query: Query, reply: bytes) -> None:
    try:
        query.reply(reply)
    except Exception:
        LOG.debug("reply_failed", exc_info=True)
        query.drop()


class RequestRouter:
    """Hands each op's queries to its lane; refuses oversized payloads before queueing."""

    def __init__(self, handler: Handler, *, max_request_bytes: int,
                 specs: tuple[LaneSpec, ...] = LANES) -> None:
        self.max_request_bytes = max_request_bytes
        self.lanes = {spec.name: Lane(spec, handler) for spec in specs}
        self._lane_of: Mapping[str, Lane] = {
            op: self.lanes[spec.name] for spec in specs for op in spec.ops}
        self._default = self.lanes[specs[0].name]  # unknown ops get their bad_request there
        self.oversized = 0

    def start(self) -> None:
        """Start every lane."""
        for lane in self.lanes.values():
            lane.start()

    def submitter(self, op: str) -> Callable[[Query], None]:
        """The Zenoh query handler for ``op``."""
        lane = self._lane_of.get(op, self._default)

        def submit(query: Query) -> None:
            if query.payload_bytes > self.max_request_bytes:
                self.oversized += 1
                _answer(query, error_reply(
                    "bad_request", f"payload of {query.payload_bytes} bytes exceeds the limit "
                    f"of {self.max_request_bytes}"))
                return
            lane.submit(op, query)

        return submit

    def stats(self) -> dict[str, Any]:
        """Each lane's queue and counters, and the oversized payloads refused."""
        return {"oversized_refused": self.oversized,
                **{name: lane.stats() for name, lane in self.lanes.items()}}

    def stop(self, deadline: float) -> None:
        """Stop every lane by ``deadline``."""
        for lane in self.lanes.values():
            lane.stop(deadline)
