# Rule: one contract for every WorldStore; each test runs against every backend.
"""The WorldStore contract: idempotence, ordering, history, types, classes, SPARQL."""

from __future__ import annotations

import pytest

from tests.store.conftest import Backend
from wm_client.model import EntityRef, PropertyValue, Value
from wm_server.store import WorldStore


def pv(entity: str, prop: str, value, t: float, source: str = "sauv1", seq: int = 1):
    return PropertyValue(entity, prop, value, t, source, seq)


def test_add_is_idempotent_on_source_and_seq(store: WorldStore) -> None:
    a = pv("target/1", "name", "a", 1.0, seq=1)
    assert store.add([a]) == 1
    assert store.add([a]) == 0
    # Same (source, seq) with another payload is still the same fact: ignored.
    assert store.add([pv("target/1", "name", "other", 9.0, seq=1)]) == 0
    # Duplicates inside one batch count once.
    b = pv("target/1", "name", "b", 2.0, seq=2)
    assert store.add([b, b, a]) == 1
    assert store.count() == 2
    assert store.latest("target/1", "name") == b
    assert store.contains("sauv1", 1) and store.contains("sauv1", 2)
    assert not store.contains("sauv1", 3) and not store.contains("iauv1", 1)
    assert sorted(store.iter_all(), key=lambda v: v.seq) == [a, b]


def test_latest_orders_by_timestamp_then_source_then_seq(store: WorldStore) -> None:
    assert store.latest("vehicle/iauv1", "position") is None
    late = pv("vehicle/iauv1", "position", (1.0, 2.0, 3.0), 10.0, "iauv1", 5)
    early = pv("vehicle/iauv1", "position", (0.0, 0.0, 0.0), 4.0, "iauv1", 9)
    store.add([late, early])
    assert store.latest("vehicle/iauv1", "position") == late
    # Equal timestamps: the greater source wins...
    tie_a = pv("task/3", "assignee", EntityRef("vehicle/iauv1"), 7.0, "aa", 50)
    tie_b = pv("task/3", "assignee", EntityRef("vehicle/iauv2"), 7.0, "sauv1", 1)
    store.add([tie_b])
    store.add([tie_a])
    assert store.latest("task/3", "assignee") == tie_b
    # ...and for the same source and timestamp, the greater seq.
    tie_c = pv("task/3", "assignee", EntityRef("vehicle/iauv3"), 7.0, "sauv1", 2)
    store.add([tie_c])
    assert store.latest("task/3", "assignee") == tie_c
    # An older value arriving late does not displace the newest.
    store.add([pv("task/3", "assignee", EntityRef("vehicle/iauv1"), 1.0, "zz", 1)])
    assert store.latest("task/3", "assignee") == tie_c


def test_history_ranges_are_closed_and_sorted(store: WorldStore) -> None:
    values = [pv("vehicle/sauv1", "speed_mps", float(i), float(t), "sauv1", i + 1)
              for i, t in enumerate([5, 1, 3, 3, 9, 7])]
    store.add(values[:3])
    store.add(values[3:])
    hist = store.history("vehicle/sauv1", "speed_mps")
    assert [v.timestamp_s for v in hist] == [1, 3, 3, 5, 7, 9]
    assert [v.seq for v in hist if v.timestamp_s == 3] == [3, 4]
    assert [v.timestamp_s for v in store.history("vehicle/sauv1", "speed_mps", 3.0, 7.0)] \
        == [3, 3, 5, 7]
    assert [v.timestamp_s for v in store.history("vehicle/sauv1", "speed_mps", start_s=6.0)] \
        == [7, 9]
    assert [v.timestamp_s for v in store.history("vehicle/sauv1", "speed_mps", end_s=3.0)] \
        == [1, 3, 3]
    assert store.history("vehicle/sauv1", "speed_mps", 7.5, 8.5) == []
    assert store.history("vehicle/sauv1", "nothing") == []
    assert store.history("vehicle/none", "speed_mps") == []


ROUND_TRIP_VALUES: list[Value] = [
    True, False, 0, -7, 2**70, 1.5, -0.0, 0.1, 1e300, 5e-324, 123456789.12345679,
    "", "plain", "unicode ünïcødé ✓ \"quoted\" 'single' \\ back\nnewline\r\t",
    "\x00\x07\x1f controls } { . ; # <iri> \\u0022 \U0001F41F", '"""', "\\", "x" * 4096,
    EntityRef("vehicle/iauv1"), EntityRef("target/a.b-c_d"),
    (), (1.0,), (1.0, -2.5, 3e-7), (0.1, 0.2, 0.30000000000000004, 1e20),
]


def test_every_value_type_round_trips(backend: Backend) -> None:
    store = backend.open()
    written = [pv("target/9", "name", v, float(i), "sauv1", i + 1)
               for i, v in enumerate(ROUND_TRIP_VALUES)]
    store.add(written)

    def check(current: WorldStore) -> None:
        got = current.history("target/9", "name")
        assert got == written
        assert sorted(current.iter_all(), key=lambda v: v.seq) == written
        for a, b in zip(got, written, strict=True):
            assert type(a.value) is type(b.value)
            if isinstance(b.value, float):
                assert repr(a.value) == repr(b.value)  # keeps the sign of -0.0

    check(store)
    if backend.durable:
        check(backend.reopen(store))


def test_classes_and_subclass_queries(store: WorldStore) -> None:
    store.add([
        pv("vehicle/sauv1", "type", "SearchAUV", 0.0, "sauv1", 1),
        pv("vehicle/iauv1", "type", "InspectionAUV", 0.0, "sauv1", 2),
        pv("target/1", "type", "Target", 0.0, "sauv1", 3),
        pv("task/1", "type", "InspectionTask", 0.0, "sauv1", 4),
    ])
    assert store.entity_class("vehicle/iauv1") == "InspectionAUV"
    assert store.entity_class("vehicle/none") is None
    assert store.entities_of("Vehicle") == ["vehicle/iauv1", "vehicle/sauv1"]
    assert store.entities_of("SearchAUV") == ["vehicle/sauv1"]
    assert store.entities_of("Task") == ["task/1"]
    assert store.entities_of("Entity") == ["target/1", "task/1", "vehicle/iauv1",
                                           "vehicle/sauv1"]
    assert store.entities_of("Mission") == []
    # A newer type value moves the entity to its new class.
    store.add([pv("task/1", "type", "Task", 5.0, "sauv1", 5)])
    assert store.entity_class("task/1") == "Task"
    assert store.entities_of("InspectionTask") == []
    assert store.entities_of("Task") == ["task/1"]


def test_latest_of_entity(store: WorldStore) -> None:
    a = pv("vehicle/iauv1", "position", (1.0, 1.0, 1.0), 1.0, "iauv1", 1)
    b = pv("vehicle/iauv1", "position", (2.0, 2.0, 2.0), 2.0, "iauv1", 2)
    c = pv("vehicle/iauv1", "status", "transit", 1.5, "iauv1", 3)
    store.add([a, b, c])
    assert store.latest_of_entity("vehicle/iauv1") == {"position": b, "status": c}
    assert store.latest_of_entity("vehicle/none") == {}


def test_max_seq_per_source(store: WorldStore) -> None:
    assert store.max_seq("iauv1") == 0
    store.add([pv("target/1", "name", "x", 0.0, "iauv1", 4),
               pv("target/1", "name", "y", 0.0, "iauv1", 2),
               pv("target/1", "name", "z", 0.0, "sauv1", 11)])
    assert store.max_seq("iauv1") == 4
    assert store.max_seq("sauv1") == 11
    store.add([pv("target/1", "name", "w", 0.0, "iauv1", 3)])
    assert store.max_seq("iauv1") == 4


def test_sparql_select_and_ask(store: WorldStore) -> None:
    store.add([
        pv("target/1", "type", "Target", 0.0, "sauv1", 1),
        pv("target/1", "targetPosition", (1.0, 2.0, 3.0), 1.0, "sauv1", 2),
        pv("target/1", "classification", "artefact", 2.0, "iauv1", 1),
        pv("target/1", "classification", "debris", 3.0, "iauv1", 2),
    ])
    rows = store.sparql(
        "SELECT ?v ?t ?pv WHERE { ?a ont:aboutEntity <https://w3id.org/auvwm/id/target/1> ;"
        " ont:aboutProperty ont:classification ; ont:latestValue ?pv ."
        " ?pv ont:hasValue ?v ; ont:hasTimestamp ?t }")
    assert rows == [{"v": "debris", "t": 3.0, "pv": "https://w3id.org/auvwm/id/pv/iauv1/2"}]
    # A PropertyValue's IRI names its source and seq: values from one vehicle.
    rows = store.sparql("SELECT ?pv ?t WHERE { ?pv ont:ofAttribute ?a ; ont:hasTimestamp ?t ."
                        " FILTER(STRSTARTS(STR(?pv), STR(id:pv\\/iauv1\\/))) } ORDER BY ?t")
    assert [r["t"] for r in rows] == [2.0, 3.0]
    assert rows[0]["pv"] == "https://w3id.org/auvwm/id/pv/iauv1/1"
    assert store.sparql("ASK { ?e a ont:Entity }") == [{"ask": True}]
    assert store.sparql("ASK { ?e a ont:Vehicle }") == [{"ask": False}]
    rows = store.sparql("SELECT ?p WHERE { ?pv ont:hasValue ?p . FILTER(isLiteral(?p) && "
                        "datatype(?p) = ont:vector) }")
    assert rows == [{"p": (1.0, 2.0, 3.0)}]
    # Optional variables that stay unbound are left out of the row.
    rows = store.sparql("SELECT ?e ?n WHERE { ?e a ont:Target OPTIONAL { ?e ont:nope ?n } }")
    assert rows == [{"e": "https://w3id.org/auvwm/id/target/1"}]


def test_sparql_sees_later_writes(store: WorldStore) -> None:
    count = "SELECT (COUNT(?pv) AS ?n) WHERE { ?pv ont:ofAttribute ?a }"
    assert store.sparql(count) == [{"n": 0}]
    store.add([pv("target/1", "name", "a", 1.0, seq=1)])
    assert store.sparql(count) == [{"n": 1}]
    store.add([pv("target/1", "name", "b", 2.0, seq=2)])
    assert store.sparql(count) == [{"n": 2}]
    latest = store.sparql("SELECT ?v WHERE { ?a ont:latestValue ?pv . ?pv ont:hasValue ?v }")
    assert latest == [{"v": "b"}]


@pytest.mark.parametrize("query, fragment", [
    ("INSERT DATA { <urn:a> <urn:b> <urn:c> }", "updates are not allowed"),
    ("PREFIX x: <urn:x#>\nDELETE WHERE { ?s ?p ?o }", "updates are not allowed"),
    ("  clear all", "updates are not allowed"),
    ("SELECT ?x WHERE {", "syntax error"),
    ("SELEKT * WHERE { ?s ?p ?o }", "syntax error"),
    ("CONSTRUCT WHERE { ?s ?p ?o }", "only SELECT and ASK"),
    ("DESCRIBE <urn:a>", "only SELECT and ASK"),
])
def test_sparql_rejects_updates_and_bad_queries(store: WorldStore, query: str,
                                                fragment: str) -> None:
    store.add([pv("target/1", "name", "a", 1.0)])
    with pytest.raises(ValueError, match=fragment):
        store.sparql(query)
    # The store keeps serving after a rejected query, and nothing was changed.
    assert store.count() == 1
    assert store.sparql("SELECT ?v WHERE { ?pv ont:hasValue ?v }") == [{"v": "a"}]


def test_sparql_rejects_non_string(store: WorldStore) -> None:
    with pytest.raises(ValueError, match="must be a string"):
        store.sparql(42)  # type: ignore[arg-type]


def test_size_bytes(backend: Backend) -> None:
    store = backend.open()
    store.add([pv("target/1", "name", "a" * 1000, float(i), "sauv1", i + 1) for i in range(50)])
    if backend.durable:
        assert store.size_bytes() > 0
    else:
        assert store.size_bytes() == 0


def test_reopen_keeps_everything(backend: Backend) -> None:
    if not backend.durable:
        pytest.skip("only durable stores survive a reopen")
    store = backend.open()
    batch = [
        pv("vehicle/iauv1", "type", "InspectionAUV", 0.0, "iauv1", 1),
        pv("vehicle/iauv1", "position", (1.0, 2.0, 3.0), 1.0, "iauv1", 2),
        pv("vehicle/iauv1", "position", (4.0, 5.0, 6.0), 2.0, "iauv1", 3),
        pv("task/1", "assignee", EntityRef("vehicle/iauv1"), 2.0, "sauv1", 7),
    ]
    store.add(batch[:2])
    store.add(batch[2:])
    store = backend.reopen(store)
    assert store.count() == 4
    assert sorted(store.iter_all(), key=lambda v: (v.source, v.seq)) == \
        sorted(batch, key=lambda v: (v.source, v.seq))
    assert store.latest("vehicle/iauv1", "position") == batch[2]
    assert store.history("vehicle/iauv1", "position") == batch[1:3]
    assert store.entities_of("Vehicle") == ["vehicle/iauv1"]
    assert store.entity_class("vehicle/iauv1") == "InspectionAUV"
    assert store.max_seq("iauv1") == 3 and store.max_seq("sauv1") == 7
    assert store.contains("sauv1", 7)
    assert store.add(batch) == 0
    # Writing after a reopen continues the indexes correctly.
    newer = pv("vehicle/iauv1", "position", (7.0, 8.0, 9.0), 3.0, "iauv1", 4)
    assert store.add([newer]) == 1
    store = backend.reopen(store)
    assert store.latest("vehicle/iauv1", "position") == newer
    assert store.sparql("SELECT ?v WHERE { ?a ont:aboutProperty ont:position ; "
                        "ont:latestValue ?pv . ?pv ont:hasValue ?v }") == [{"v": (7.0, 8.0, 9.0)}]


def test_closed_store_refuses_writes(backend: Backend) -> None:
    store = backend.open()
    store.close()
    with pytest.raises(RuntimeError, match="closed"):
        store.add([pv("target/1", "name", "a", 1.0)])
    store.close()  # closing twice is harmless


def test_sparql_refuses_unbounded_results(store: WorldStore,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    from wm_server.store import sparql

    store.add([pv("target/1", "name", str(i), float(i), "sauv1", i + 1) for i in range(5)])
    monkeypatch.setattr(sparql, "MAX_ROWS", 4)
    query = "SELECT ?pv WHERE { ?pv ont:ofAttribute ?a }"
    with pytest.raises(ValueError, match="more than 4 solutions; add a LIMIT"):
        store.sparql(query)
    assert len(store.sparql(query + " LIMIT 4")) == 4
