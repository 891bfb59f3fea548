# Rule: attacks on a real `auvwm server` process (127.0.0.1, free port, temp data dir),
# each one that stalled, bloated or hung the previous main: a hostile SPARQL query must
# not delay latest/assert/stats or the link's TDMA slots, SIGTERM must stop the server
# within 5 s even mid-query, and oversized payloads must not reach its memory.
"""Bounded, isolated requests on the live daemon."""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.helpers.waiting import wait_for
from wm_client.api import RequestRejected
from wm_client.client import ZenohClient
from wm_client.model import NewValue
from wm_client.transport import Session
from wm_client.wire import pack, unpack

from .conftest import LiveServer, linked_server

pytestmark = pytest.mark.live
VALUES = " ".join(str(i) for i in range(100))
HOSTILE = ("SELECT (COUNT(*) AS ?n) WHERE { " + " ".join(
    f"VALUES ?{v} {{ {VALUES} }}" for v in "abcde") + " }")
TIME_LIMIT_S = 2.0


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    yield from linked_server(tmp_path_factory.mktemp("hostile"),
                             "--sparql-timeout-s", str(TIME_LIMIT_S))


def _link_stats(endpoint: str) -> dict[str, Any]:
    import json

    # A query sent as soon as a session opens can miss the queryable (its declaration
    # has not reached the new session yet): ask until it answers.
    with Session.open(mode="client", connect=[endpoint]) as session:
        replies = wait_for(lambda: session.query("auvwm/sauv1/link/stats", b"", 2.0).replies,
                           10.0, "the link stats queryable")
    out: dict[str, Any] = json.loads(replies[0])
    return out


def test_a_hostile_query_delays_neither_cheap_ops_nor_the_link(server: LiveServer) -> None:
    with ZenohClient(server.endpoint, "sauv1", timeout_s=10.0) as victim, \
            ZenohClient(server.endpoint, "sauv1", timeout_s=30.0) as attacker:
        victim.assert_values([NewValue("target/1", "type", "Target", 0.0)])
        assert victim.sparql("ASK { ?s ?p ?o }") == [{"ask": True}]  # the worker is up
        link_before = _link_stats(server.endpoint)
        outcome: list[BaseException | None] = []

        def attack() -> None:
            try:
                attacker.sparql(HOSTILE)
                outcome.append(None)
            except RequestRejected as exc:
                outcome.append(exc)

        thread = threading.Thread(target=attack)
        started = time.monotonic()
        thread.start()
        worst_s = 0.0
        ops = 0
        while thread.is_alive() and time.monotonic() - started < 20.0:
            t0 = time.monotonic()
            victim.latest("target/1", "type")
            victim.stats()
            victim.assert_raw([["target/1", "name", f"n{ops}", None]])
            worst_s = max(worst_s, (time.monotonic() - t0) / 3)
            ops += 1
        thread.join(10.0)
        cancelled_after_s = time.monotonic() - started
        assert outcome and isinstance(outcome[0], RequestRejected), outcome
        assert outcome[0].code == "query_timeout", outcome[0]
        assert cancelled_after_s < TIME_LIMIT_S + 3.0
        assert ops > 10 and worst_s < 0.5, (ops, worst_s)
        link_after = _link_stats(server.endpoint)
        assert link_after["slots"] > link_before["slots"]
        assert link_after["slots_missed"] == link_before["slots_missed"]
        assert victim.sparql("SELECT (COUNT(?s) AS ?n) WHERE { ?s a ont:Target }") == [{"n": 1}]
        assert victim.stats()["sparql"]["timeouts"] == 1


def test_a_flood_of_latest_starves_neither_other_clients_nor_the_link(server: LiveServer
                                                                      ) -> None:
    # `latest` is answered on the Zenoh thread that received it, with no lane queue to
    # bound it: a client flooding it from eight threads must only slow itself down.
    with ZenohClient(server.endpoint, "sauv1", timeout_s=10.0) as victim:
        victim.assert_values([NewValue("target/2", "type", "Target", 0.0)])
        link_before = _link_stats(server.endpoint)
        served_before = victim.stats()["lanes"]["inline"]["served"]
        stop = threading.Event()
        flooded = [0] * 8

        def flood(index: int) -> None:
            with Session.open(mode="client", connect=[server.endpoint]) as session:
                request = pack({"entity": "target/2", "prop": "type"})
                while not stop.is_set():
                    result = session.query("auvwm/sauv1/wm/latest", request, 5.0)
                    flooded[index] += len(result.replies)

        threads = [threading.Thread(target=flood, args=(i,)) for i in range(8)]
        for thread in threads:
            thread.start()
        try:
            started = time.monotonic()
            worst_s, ops = 0.0, 0
            while time.monotonic() - started < 4.0:
                t0 = time.monotonic()
                victim.stats()
                victim.assert_raw([["target/2", "name", f"n{ops}", None]])
                assert victim.latest("target/2", "name") is not None
                worst_s = max(worst_s, (time.monotonic() - t0) / 3)
                ops += 1
        finally:
            stop.set()
            for thread in threads:
                thread.join(10.0)
        assert sum(flooded) > 100, flooded  # the flood was answered, not refused
        assert victim.stats()["lanes"]["inline"]["served"] - served_before >= sum(flooded)
        assert ops > 10 and worst_s < 0.5, (ops, worst_s)
        link_after = _link_stats(server.endpoint)
        assert link_after["slots"] > link_before["slots"]
        assert link_after["slots_missed"] == link_before["slots_missed"]


def test_service_is_refused_at_once_and_the_server_stays_responsive(server: LiveServer
                                                                    ) -> None:
    import socket

    with socket.socket() as silent, ZenohClient(server.endpoint, "sauv1", timeout_s=10.0) as c:
        silent.bind(("127.0.0.1", 0))
        silent.listen(1)
        silent.settimeout(0.2)
        port = silent.getsockname()[1]
        t0 = time.monotonic()
        with pytest.raises(RequestRejected, match="SERVICE is not allowed"):
            c.sparql(f"SELECT * WHERE {{ SERVICE <http://127.0.0.1:{port}/x> {{ ?s ?p ?o }} }}")
        assert time.monotonic() - t0 < 1.0
        with pytest.raises(TimeoutError):
            silent.accept()
        assert c.stats()["vehicle"] == "sauv1"


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


def test_oversized_payloads_never_reach_the_servers_memory(server: LiveServer) -> None:
    before_mb = _rss_mb(server.proc.pid)
    payload = pack({"values": [["target/1", "name", "x" * 4000, None]] * 900})  # ~3.6 MiB
    assert 1_048_576 < len(payload) < 4 * 1_048_576
    with Session.open(mode="client", connect=[server.endpoint]) as session:
        replies: list[bytes] = []

        def send() -> None:
            result = session.query("auvwm/sauv1/wm/assert", payload, 20.0)
            replies.extend(result.replies)

        threads = [threading.Thread(target=send) for _ in range(40)]  # 144 MiB on the wire
        for t in threads:
            t.start()
        for t in threads:
            t.join(60.0)
    assert len(replies) == 40
    for raw in replies:
        reply = unpack(raw)
        assert reply["ok"] is False and reply["error"]["code"] == "bad_request"
        assert "exceeds the limit of 1048576" in reply["error"]["message"]
    assert _rss_mb(server.proc.pid) - before_mb < 60.0
    huge = b"\x80" * (16 * 1024 * 1024)  # past the transport's limit: Zenoh drops it
    with Session.open(mode="client", connect=[server.endpoint]) as session:
        results = []
        threads = [threading.Thread(target=lambda: results.append(
            session.query("auvwm/sauv1/wm/assert", huge, 3.0))) for _ in range(8)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(30.0)
    assert not any(r.replies for r in results)
    assert _rss_mb(server.proc.pid) - before_mb < 60.0
    with ZenohClient(server.endpoint, "sauv1", timeout_s=5.0) as c:
        assert c.stats()["lanes"]["oversized_refused"] >= 40


def test_sigterm_stops_the_server_within_5_s_even_mid_query(tmp_path: Path, free_port) -> None:
    live = LiveServer("sauv1", tmp_path / "data", free_port(), "--sparql-timeout-s", "60")
    try:
        live.wait_ready()
        with ZenohClient(live.endpoint, "sauv1", timeout_s=30.0) as c:
            c.assert_values([NewValue("target/1", "type", "Target", 0.0)])
            thread = threading.Thread(target=lambda: _ignore(c.sparql, HOSTILE), daemon=True)
            thread.start()
            time.sleep(1.0)  # the query is running in the worker now
            t0 = time.monotonic()
            live.proc.send_signal(signal.SIGTERM)
            code = live.proc.wait(10.0)
            assert time.monotonic() - t0 < 5.0 and code == 0, live.log()[-2000:]
    finally:
        live.kill()


def _ignore(fn: Any, *args: object) -> None:
    with contextlib.suppress(Exception):
        fn(*args)
