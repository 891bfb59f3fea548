# Rule: the daemon's request lanes, driven by hand with stand-in queries: bounded in
# requests and bytes (`busy` at once past either), oversized payloads refused before they
# are queued, and a blocked lane never holding up another.
"""RequestRouter and Lane: bounded queues, busy replies, lanes independent."""

from __future__ import annotations

import threading
import time

from tests.helpers.waiting import wait_for
from wm_client.wire import unpack
from wm_server.request_lanes import LANES, LaneSpec, RequestRouter


class FakeQuery:
    def __init__(self, payload: bytes, payload_bytes: int | None = None) -> None:
        self.payload = payload
        self.payload_bytes = len(payload) if payload_bytes is None else payload_bytes
        self.replies: list[bytes] = []
        self.answered = threading.Event()

    def reply(self, data: bytes) -> None:
        self.replies.append(data)
        self.answered.set()

    def drop(self) -> None:
        self.answered.set()


SPECS = (LaneSpec("fast", ("latest",), 1, 100, 10_000),
         LaneSpec("query", ("sparql",), 1, 3, 1_000))


def _router(gate: threading.Event) -> RequestRouter:
    def handler(op: str, payload: bytes) -> bytes:
        if op == "sparql":
            gate.wait(10.0)
        return b"\x80"

    router = RequestRouter(handler, max_request_bytes=2_000, specs=SPECS)
    router.start()
    return router


def _code(query: FakeQuery) -> str:
    reply = unpack(query.replies[0])
    return "ok" if reply == {} else reply["error"]["code"]


def test_a_lane_full_in_bytes_answers_busy_at_once() -> None:
    gate = threading.Event()
    router = _router(gate)
    try:
        submit = router.submitter("sparql")
        running = FakeQuery(b"q" * 10)
        submit(running)  # taken by the worker, which blocks on the gate
        wait_for(lambda: router.stats()["query"]["queued"] == 0, 5.0, "the worker")
        queued = [FakeQuery(b"x" * 400), FakeQuery(b"x" * 400)]
        for q in queued:
            submit(q)
        over = FakeQuery(b"x" * 400)  # 1,200 bytes > 1,000
        started = time.monotonic()
        submit(over)
        assert over.answered.is_set() and time.monotonic() - started < 0.5
        assert _code(over) == "busy"
        assert "retry later" in unpack(over.replies[0])["error"]["message"]
        assert router.stats()["query"]["busy"] == 1
        gate.set()
        for q in (running, *queued):
            assert q.answered.wait(5.0) and _code(q) == "ok"
    finally:
        gate.set()
        router.stop(time.monotonic() + 2.0)


def test_a_lane_full_in_requests_answers_busy() -> None:
    gate = threading.Event()
    router = _router(gate)
    try:
        submit = router.submitter("sparql")
        queries = [FakeQuery(b"q") for _ in range(5)]  # 1 running + 3 queued + 1 busy
        submit(queries[0])
        wait_for(lambda: router.stats()["query"]["queued"] == 0, 5.0, "the worker")
        for q in queries[1:]:
            submit(q)
        assert [q.answered.is_set() for q in queries].count(True) == 1
        assert _code(queries[-1]) == "busy"
    finally:
        gate.set()
        router.stop(time.monotonic() + 2.0)


def test_an_oversized_payload_is_refused_without_queueing() -> None:
    gate = threading.Event()
    router = _router(gate)
    try:
        big = FakeQuery(b"", payload_bytes=16 * 1024 * 1024)
        router.submitter("latest")(big)
        assert big.answered.is_set() and _code(big) == "bad_request"
        assert "exceeds the limit of 2000" in unpack(big.replies[0])["error"]["message"]
        assert router.stats()["oversized_refused"] == 1
        assert router.stats()["fast"]["served"] == 0
    finally:
        gate.set()
        router.stop(time.monotonic() + 2.0)


def test_a_blocked_lane_does_not_delay_another() -> None:
    gate = threading.Event()
    router = _router(gate)
    try:
        router.submitter("sparql")(FakeQuery(b"q"))
        quick = FakeQuery(b"l")
        router.submitter("latest")(quick)
        assert quick.answered.wait(2.0) and _code(quick) == "ok"
    finally:
        gate.set()
        router.stop(time.monotonic() + 2.0)


def test_every_api_op_has_a_lane_and_an_access_rule() -> None:
    from wm_client.access import READ_OPS, WRITE_OPS
    from wm_server.request_lanes import LANES
    from wm_server.requests import OPS

    laned = [op for spec in LANES for op in spec.ops]
    assert sorted(laned) == sorted(OPS), "an op without a lane (or a lane op that is gone)"
    assert sorted((*READ_OPS, *WRITE_OPS)) == sorted(OPS), "an op no role may call"


def test_a_lane_without_threads_answers_on_the_receiving_thread() -> None:
    # `latest` is answered on the Zenoh thread that received it: no hand-over to a worker,
    # whose wake-up is what a busy indexer or a SPARQL worker delays.
    answered_on: list[int] = []

    def handler(op: str, payload: bytes) -> bytes:
        answered_on.append(threading.get_ident())
        return b"\x80"

    router = RequestRouter(handler, max_request_bytes=100,
                           specs=(LaneSpec("inline", ("latest",), 0, 0, 50),))
    router.start()
    query = FakeQuery(b"\x80")
    router.submitter("latest")(query)
    assert query.answered.is_set() and _code(query) == "ok"
    assert answered_on == [threading.get_ident()]
    assert router.stats()["inline"]["served"] == 1
    oversized = FakeQuery(b"", payload_bytes=101)  # the size limit still applies first
    router.submitter("latest")(oversized)
    assert _code(oversized) == "bad_request" and len(answered_on) == 1
    router.stop(time.monotonic() + 1.0)


def test_only_latest_is_answered_inline_in_the_daemon() -> None:
    inline = [spec for spec in LANES if spec.threads == 0]
    assert [spec.ops for spec in inline] == [("latest",)]


def test_a_large_payload_is_refused_unread_on_the_receiving_thread() -> None:
    # An attack on the inline lane: a 1 MiB `latest` would be decoded on Zenoh's own
    # thread. It is refused by its size alone; the handler never sees it.
    seen: list[bytes] = []

    def handler(op: str, payload: bytes) -> bytes:
        seen.append(payload)
        return b"\x80"

    router = RequestRouter(handler, max_request_bytes=2 * 1024 * 1024, specs=LANES)
    router.start()
    big = FakeQuery(b"\x81" + b"x" * (1024 * 1024))
    router.submitter("latest")(big)
    assert big.answered.is_set() and _code(big) == "bad_request"
    assert b"at most 4096 bytes" in big.replies[0] and seen == []
    small = FakeQuery(b"\x80")
    router.submitter("latest")(small)
    assert _code(small) == "ok" and seen == [b"\x80"]
    router.stop(time.monotonic() + 1.0)
