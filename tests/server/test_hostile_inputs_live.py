# Rule: the attack classes of tests/server/test_hostile_inputs.py and the SPARQL guard's,
# sent as raw payloads to a real `auvwm server --link` (127.0.0.1, free port, temp data
# dir). After each class the server must still answer `stats` and `latest` within a
# deadline, its SPARQL worker must not have died, and its link must keep every slot.
"""Hostile requests against the live daemon: clear refusals, no worker deaths, no stall."""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import msgpack
import pytest

from tests.helpers.waiting import wait_for
from wm_client.transport import Session
from wm_client.wire import pack, unpack

from .conftest import LiveServer, linked_server

pytestmark = pytest.mark.live
DEADLINE_S = 2.0
UNREACHABLE = "http://127.0.0.1:9/x"
ATTACKS: dict[str, list[tuple[str, bytes, str]]] = {
    # op, payload, a fragment the bad_request message must hold ("" for: answered ok)
    "service hidden from a lexer": [
        ("sparql", pack({"query": q}), "SERVICE is not allowed") for q in (
            f"PREFIX e: <http://x/> SELECT * WHERE {{ BIND(e:a\\# AS ?x) SERVICE <{UNREACHABLE}>"
            " { ?a ?b ?c } }",
            f"PREFIX : <{UNREACHABLE}> SELECT * WHERE {{ BIND(1 AS ?a) FILTER(?a<2)SERVICE:#>\n"
            "{ ?s ?p ?o } }",
            f"SELECT * WHERE {{ BIND(1 AS ?a) FILTER(?a<'x)>') SERVICE <{UNREACHABLE}> "
            "{ ?s ?p ?o } } #'",
            "SELECT * WHERE { \\u0053ERVICE <http://127.0.0.1:9/> {} }")],
    "queries that killed the worker": [
        ("sparql", pack({"query": "SELECT * WHERE " + "{" * 4000 + "}" * 4000}),
         "nests brackets"),
        ("sparql", pack({"query": "SELECT (123456789012345678901234567890 AS ?x) {}"}), ""),
    ],
    "values the link or the clients cannot carry": [
        ("assert", pack({"values": [["target/1", "name", "x", -1e17]]}),
         "beyond what the link carries"),
        ("assert", pack({"values": [["mission/1", "term", 2**64 - 1, None]]}),
         "signed 64-bit"),
        ("assert", pack({"values": [["target/1", "name", "x" * 4000, None]]}),
         "does not fit in one 512-byte link packet"),
    ],
    "malformed msgpack and odd shapes": [
        ("assert", b"\xc1", "not valid msgpack"),
        ("latest", b"\x81\xa6entity", "not valid msgpack"),
        ("latest", msgpack.packb({"entity": "target/1", "prop": "type"}) + b"\x00",
         "not valid msgpack"),
        ("history", pack({"entity": "target/1", "prop": "type", "start_s": "x"}),
         "must be a number"),
        ("interest", pack({"interests": [{"entity_glob": "t" * 129}]}), "entity_glob"),
        ("entities", msgpack.packb({"cls": msgpack.ExtType(7, b"")}), "ext type"),
        ("stats", msgpack.packb([1] * 3), "must be a msgpack map"),
    ],
}


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    yield from linked_server(tmp_path_factory.mktemp("hostile_inputs"))


def _ask(session: Session, op: str, payload: bytes) -> dict[str, Any]:
    started = time.monotonic()
    replies = session.query(f"auvwm/sauv1/wm/{op}", payload, 10.0).replies
    assert replies, f"{op}: no reply"
    assert op == "sparql" or time.monotonic() - started < DEADLINE_S, op
    reply: dict[str, Any] = unpack(replies[0])
    return reply


def _link_stats(session: Session) -> dict[str, Any]:
    import json

    raw = wait_for(lambda: session.query("auvwm/sauv1/link/stats", b"", 2.0).replies, 10.0,
                   "the link stats queryable")
    out: dict[str, Any] = json.loads(raw[0])
    return out


@pytest.mark.parametrize("attack_class", sorted(ATTACKS))
def test_each_attack_class_is_refused_clearly_and_the_server_keeps_serving(
        server: LiveServer, attack_class: str) -> None:
    with Session.open(mode="client", connect=[server.endpoint]) as session:
        wait_for(lambda: session.query("auvwm/sauv1/wm/stats", b"", 2.0).replies, 10.0,
                 "the stats queryable")
        setup = [["target/1", "type", "Target", None], ["mission/1", "type", "Mission", None]]
        assert _ask(session, "assert", pack({"values": setup}))["ok"]
        assert _ask(session, "sparql", pack({"query": "ASK {}"}))["ok"]  # the worker is up
        sparql_before = _ask(session, "stats", b"")["result"]["sparql"]
        link_before = _link_stats(session)
        for op, payload, fragment in ATTACKS[attack_class]:
            reply = _ask(session, op, payload)
            if fragment:
                assert reply["ok"] is False, (op, reply)
                assert reply["error"]["code"] == "bad_request", (op, reply)
                assert fragment in reply["error"]["message"], (op, reply)
            else:
                assert reply["ok"] is True, (op, reply)
            stats = _ask(session, "stats", b"")  # within DEADLINE_S, after every attack
            assert stats["ok"] and stats["result"]["vehicle"] == "sauv1"
            latest = _ask(session, "latest", pack({"entity": "target/1", "prop": "type"}))
            assert latest["ok"] and latest["result"][2] == "Target"
        result = _ask(session, "stats", b"")["result"]
        assert result["errors_by_code"].get("internal", 0) == 0, result["errors_by_code"]
        sparql_after = result["sparql"]
        assert sparql_after["failed"] == sparql_before["failed"], sparql_after  # no deaths
        assert sparql_after["workers_started"] == sparql_before["workers_started"]
        def next_slot() -> dict[str, Any]:
            now = _link_stats(session)
            return now if now["slots"] > link_before["slots"] else {}

        link_after: dict[str, Any] = wait_for(next_slot, 15.0, "the link's next slot")
        assert link_after["slots_missed"] == link_before["slots_missed"]
    assert server.proc.poll() is None
