# Rule: attacks on the request path and the link that the issue-11 hardening missed, each
# one accepted (or answered `internal`) by the previous main: ints msgpack, the RDF store
# and the clients cannot carry, timestamps and strings the link cannot carry, SPARQL
# results msgpack cannot encode. Every one must be a `bad_request`, or dropped and counted.
"""Hostile values at the API and over the link, and a structured fuzz of every op."""

from __future__ import annotations

from typing import Any

import msgpack
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wm_client import wire
from wm_client.clock import ManualClock
from wm_client.interest import Interest
from wm_client.model import PropertyValue
from wm_client.vocabulary import CLASS_NAMES, PROPERTIES
from wm_server.requests import OPS, handle_request
from wm_server.service import WorldModelService
from wm_server.store.memory import MemoryStore
from wm_server.sync.builder import PacketBuilder
from wm_server.sync.core import SyncCore

KEY = b"k" * 32
ROSTER = ["iauv1", "sauv1"]
SETUP = [["task/1", "type", "InspectionTask", None], ["target/1", "type", "Target", None],
         ["mission/1", "type", "Mission", None]]


def call(service: WorldModelService, op: str, body: Any) -> dict[str, Any]:
    reply = wire.unpack(handle_request(service, op, wire.pack(body)))
    assert isinstance(reply, dict)
    return reply


def refused(service: WorldModelService, op: str, body: Any, fragment: str) -> None:
    reply = call(service, op, body)
    assert reply["ok"] is False and reply["error"]["code"] == "bad_request", reply
    assert fragment in reply["error"]["message"], reply["error"]["message"]


class Pair:
    """A server under attack (sauv1) and a peer (iauv1) that wants everything."""

    def __init__(self, *, high_water_values: int | None = 1000,
                 max_future_s: float | None = 60.0, packet_bytes: int | None = None) -> None:
        self.clock = ManualClock(1000.0)
        self.sync = SyncCore("sauv1", KEY, class_of=lambda _e: None, roster=ROSTER,
                             high_water_values=high_water_values)
        self.service = WorldModelService("sauv1", MemoryStore(), clock=self.clock,
                                         max_future_s=max_future_s)
        self.service.attach_sync(self.sync, packet_bytes)
        self.peer = SyncCore("iauv1", KEY, class_of=lambda _e: None, roster=ROSTER)
        self.peer.set_local_interests([Interest()], 1000.0)
        self.sync.set_local_interests([Interest()], 1000.0)
        self.received: list[PropertyValue] = []
        assert call(self.service, "assert", {"values": SETUP})["ok"]

    def cycles(self, n: int) -> None:
        for _ in range(n):
            self.clock.advance(5.0)
            packet = self.service.link_packet(self.clock.now_s(), 512)
            if packet is not None:
                self.received += self.peer.receive_packet(packet, self.clock.now_s())
            answer = self.peer.packet_to_send(self.clock.now_s(), 512)
            if answer is not None:
                self.service.link_receive(answer, self.clock.now_s())


@pytest.mark.parametrize("number", [2**63, 2**64 - 1])
def test_an_int_beyond_64_signed_bits_is_a_bad_request(number: int) -> None:
    # msgpack carries up to 2^64-1; the RDF store's integers and every client stop at 2^63
    pair = Pair()
    refused(pair.service, "assert", {"values": [["mission/1", "term", number, None]]},
            "signed 64-bit")
    assert pair.service.latest("mission/1", "term") is None


def test_a_peers_int_beyond_64_bits_is_dropped_and_counted() -> None:
    # the link carries 140-bit ints: a key holder's 2^100 was stored and then served to
    # local clients as a *string* (msgpack's fallback), where every reader expects an int
    pair = Pair()
    builder = PacketBuilder(key=KEY, source="iauv1", packet_seq=1, base_time_s=999.0,
                            interest_hash=0, max_bytes=512, roster=ROSTER)
    assert builder.try_add(PropertyValue("mission/9", "type", "Mission", 999.0, "iauv1", 1),
                           "Mission")
    assert builder.try_add(PropertyValue("mission/9", "term", 2**100, 999.0, "iauv1", 2),
                           "Mission")
    assert pair.service.link_receive(builder.finish(), 1000.5) == 1  # the type only
    assert pair.service.counters["link_values_rejected"] == 1
    assert call(pair.service, "latest", {"entity": "mission/9", "prop": "term"})["result"] is None


@pytest.mark.parametrize("timestamp_s", [-1e17, -1e300, -4.7e16])
def test_a_timestamp_the_link_cannot_carry_is_a_bad_request(timestamp_s: float) -> None:
    # accepted before, then given up by the link as unencodable: stored here, never sent
    pair = Pair()
    refused(pair.service, "assert", {"values": [["target/1", "name", "t", timestamp_s]]},
            "beyond what the link carries")


def test_without_a_future_limit_the_link_range_still_bounds_timestamps() -> None:
    pair = Pair(max_future_s=None)
    refused(pair.service, "assert", {"values": [["target/1", "name", "t", 1e17]]},
            "beyond what the link carries")


def test_a_far_past_timestamp_the_link_carries_reaches_the_peer() -> None:
    pair = Pair()
    reply = call(pair.service, "assert", {"values": [["target/1", "name", "old", -1e15]]})
    assert reply["ok"], reply
    pair.cycles(6)
    assert ("target/1", "name", -1e15) in [(v.entity, v.prop, v.timestamp_s)
                                           for v in pair.received]
    assert pair.sync.stats()["values_unencodable"] == 0


def test_values_larger_than_a_packet_cannot_keep_the_link_busy_forever() -> None:
    # A 4,000-character string (the API allows 4,096) never fits a 512-byte packet; each
    # stayed owed to the peer for good, so a handful above the high-water mark refused
    # every RELIABLE assert of the vehicle forever.
    pair = Pair(high_water_values=5)
    pair.cycles(3)
    values = [[f"mission/{i}", "type", "Mission", None] for i in range(2, 9)]
    values += [[f"mission/{i}", "allocationMethod", "x" * 4000, None] for i in range(2, 9)]
    assert call(pair.service, "assert", {"values": values})["ok"]
    pair.cycles(12)
    assert pair.sync.stats()["values_too_large"] == 7  # counted once each, not per slot
    backlog = pair.service.backlog()
    assert not backlog.busy and backlog.peers[0].values == 0, backlog
    reply = call(pair.service, "assert", {"values": [["target/1", "classification", "wreck",
                                                      None]]})
    assert reply["ok"], reply
    pair.cycles(4)
    assert ("target/1", "classification") in [(v.entity, v.prop) for v in pair.received]


def test_a_value_too_large_for_any_link_packet_is_a_bad_request() -> None:
    # The live server knows its link's packet size: a value that can never fit one would
    # be stored here and never reach a peer, so the writer is told at once instead.
    pair = Pair(packet_bytes=512)
    refused(pair.service, "assert", {"values": [
        ["mission/2", "type", "Mission", None],
        ["mission/2", "allocationMethod", "x" * 4000, None]]},
        "does not fit in one 512-byte link packet")
    assert pair.service.latest("mission/2", "type") is None  # nothing of the batch stored
    assert call(pair.service, "assert", {"values": [
        ["mission/2", "type", "Mission", None],
        ["mission/2", "allocationMethod", "y" * 300, None]]})["ok"]
    pair.cycles(4)
    assert ("mission/2", "allocationMethod") in [(v.entity, v.prop) for v in pair.received]
    assert pair.sync.stats()["values_too_large"] == 0


@pytest.mark.parametrize("expression, text", [
    ("123456789012345678901234567890", "123456789012345678901234567890"),
    ("STRDT('-99999999999999999999', xsd:integer)", "-99999999999999999999")])
def test_a_sparql_integer_beyond_64_bits_is_answered_as_text(expression: str, text: str
                                                              ) -> None:
    # msgpack cannot encode it: `internal` in-process, and the query worker died on it
    pair = Pair()
    reply = call(pair.service, "sparql", {"query": f"SELECT ({expression} AS ?x) {{}}"})
    assert reply == {"ok": True, "result": [{"x": text}]}


# ------------------------------------------------------------------ structured fuzzing
# Requests of the right shape with hostile leaves: the shape gets past the first checks,
# so the leaves reach the deeper ones (the service's, the store's, the link's).
_PROPS = [p.name for p in PROPERTIES]
_numbers = st.one_of(
    st.floats(), st.integers(-(2**63), 2**64 - 1),
    st.sampled_from([0.0, -0.0, 5e-324, 2.0**53, 2.0**62, -(2.0**62), 1e16, -1e16, -1e17,
                     1060.0, 1060.0 + 1e-9, 2**63, 2**63 - 1, -(2**63)]))
_ids = st.one_of(
    st.sampled_from(["target/1", "task/1", "mission/1", "vehicle/iauv1", "target/007",
                     "a/" + "x" * 64, "a" * 32 + "/x", "target/1\u200f", "target/1\u0301"]),
    st.text(max_size=40), st.text(max_size=8).map(lambda s: "target/" + s))
_leaves = st.one_of(
    st.none(), st.booleans(), _numbers, st.text(max_size=16), st.binary(max_size=6),
    st.sampled_from(sorted(CLASS_NAMES) + _PROPS), _ids,
    _ids.map(lambda s: msgpack.ExtType(1, s.encode("utf-8", "surrogatepass"))),
    st.builds(msgpack.ExtType, st.integers(0, 127), st.binary(max_size=4)))
_values = st.one_of(_leaves, st.lists(_leaves, max_size=18),
                    st.lists(_numbers, min_size=3, max_size=3))
_items = st.one_of(
    st.tuples(_ids, st.sampled_from(_PROPS), _values, st.one_of(st.none(), _numbers)).map(list),
    st.tuples(_ids, st.sampled_from(_PROPS), _values).map(list), st.lists(_leaves, max_size=5))
_interest = st.one_of(st.fixed_dictionaries({}, optional={
    "cls": st.one_of(st.sampled_from(sorted(CLASS_NAMES)), _leaves),
    "props": st.one_of(st.lists(st.sampled_from(_PROPS), max_size=30), _leaves),
    "entity_glob": st.one_of(st.text(max_size=130), _leaves)}), _leaves)
_BODIES: dict[str, st.SearchStrategy[Any]] = {
    "assert": st.fixed_dictionaries({"values": st.lists(_items, max_size=6)}),
    "latest": st.fixed_dictionaries({"entity": _ids | _leaves,
                                     "prop": st.sampled_from(_PROPS) | _leaves}),
    "history": st.fixed_dictionaries(
        {"entity": _ids, "prop": st.sampled_from(_PROPS)},
        optional={"start_s": _numbers | _leaves, "end_s": _numbers | _leaves}),
    "entities": st.fixed_dictionaries({"cls": st.sampled_from(sorted(CLASS_NAMES)) | _leaves}),
    "sparql": st.fixed_dictionaries({"query": st.sampled_from([
        "SELECT * WHERE { ?s ?p ?o }", "SELECT (1e400 AS ?x) (-0.0 AS ?z) (0e0/0 AS ?n) {}",
        "SELECT (99999999999999999999 AS ?x) {}", "SELECT (BNODE() AS ?b) {}",
        "SELECT (STRDT('1 2 x', ont:vector) AS ?v) {}", "SELECT ?g WHERE { GRAPH ?g {} }",
        "SELECT (<< <a:x> <a:y> <a:z> >> AS ?t) {}", "ask {}"]) | _leaves}),
    "interest": st.fixed_dictionaries({"interests": st.lists(_interest, max_size=34) | _leaves}),
    "stats": st.dictionaries(st.text(max_size=3), _leaves, max_size=2),
    "liveness": st.dictionaries(st.text(max_size=3), _leaves, max_size=1),
    "backlog": st.dictionaries(st.text(max_size=3), _leaves, max_size=1),
}


@settings(max_examples=250, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(data=st.data())
def test_no_well_shaped_hostile_request_is_internal_or_poisons_the_link(data: st.DataObject
                                                                        ) -> None:
    op = data.draw(st.sampled_from(OPS))
    body = data.draw(_BODIES[op])
    pair = Pair()
    payload = msgpack.packb(body, use_bin_type=True, unicode_errors="surrogatepass")
    reply = wire.unpack(handle_request(pair.service, op, payload))
    assert reply["ok"] or reply["error"]["code"] == "bad_request", reply
    if reply["ok"] and op == "assert":  # what the API accepts, the link carries
        pair.cycles(3)
        stats = pair.sync.stats()
        assert stats["values_unencodable"] == 0 and stats["values_too_large"] == 0, stats
