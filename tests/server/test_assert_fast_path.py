# Rule: the assert path's fast paths (per-batch caches, canonical-value shortcuts, batch
# notifications, the reusable Packer) must give exactly what the plain checks give.
"""Fast-path equivalence of the batched assert path and batch change subscriptions."""

from __future__ import annotations

from collections.abc import Sequence

import msgpack
import pytest

from wm_client import wire
from wm_client.clock import ManualClock
from wm_client.model import (
    EntityRef,
    InvalidKnowledge,
    NewValue,
    PropertyValue,
    ValueType,
    coerce_value,
)
from wm_client.vocabulary import property_term
from wm_server.notifications import ClassOf
from wm_server.service import WorldModelService
from wm_server.store.memory import MemoryStore
from wm_server.value_checks import coerce_for

VECTOR_CASES: list[object] = [
    (1.0, 2.0, 3.0), (1, 2, 3), (1.0, 2, 3.5), [1.0, 2.0, 3.0], (1.0, 2.0),
    (1.0, float("nan"), 2.0), (1.0, float("inf"), 2.0), (True, 1.0, 2.0), ("a", 1.0, 2.0),
    (1.0,) * 17, 3.0, "x",
]
FLOAT_CASES: list[object] = [1.5, 2, float("nan"), float("-inf"), True, "1.0", 0.0, -0.0]


def _outcome(call: object) -> tuple[str, object]:
    assert callable(call)
    try:
        return ("ok", call())
    except InvalidKnowledge as exc:
        return ("error", str(exc))


@pytest.mark.parametrize("value", VECTOR_CASES)
def test_vector_fast_path_matches_coerce_value(value: object) -> None:
    term = property_term("position")
    assert term.value_type is ValueType.VECTOR
    fast = _outcome(lambda: coerce_for(value, term))
    slow = _outcome(lambda: coerce_value(value, term.value_type, vector_len=term.vector_len))
    assert fast == slow
    if fast[0] == "ok":
        assert all(type(c) is float for c in fast[1])  # type: ignore[attr-defined]


@pytest.mark.parametrize("value", FLOAT_CASES)
def test_float_fast_path_matches_coerce_value(value: object) -> None:
    term = property_term("speed_mps")
    assert term.value_type is ValueType.FLOAT
    fast = _outcome(lambda: coerce_for(value, term))
    slow = _outcome(lambda: coerce_value(value, term.value_type, vector_len=term.vector_len))
    assert fast == slow
    if fast[0] == "ok":
        assert type(fast[1]) is float


def _service() -> WorldModelService:
    service = WorldModelService("sauv1", MemoryStore(), clock=ManualClock())
    service.assert_values([NewValue("vehicle/a", "type", "SearchAUV", 0.0)])
    return service


@pytest.mark.parametrize(
    ("bad", "fragment"),
    [
        (NewValue("vehicle/a", "speed_mps", 1.0, float("nan")), "values[2] (vehicle/a "
                                                                "speed_mps): timestamp_s"),
        (NewValue("vehicle/a", "speed_mps", 1.0, 7), None),  # an int timestamp is fine
        (NewValue("vehicle/a", "speed_mps", 1.0, True), "timestamp_s must be a number"),
        (NewValue("Vehicle A", "speed_mps", 1.0, 1.0), "values[2] (Vehicle A speed_mps)"),
        (NewValue("vehicle/a", "position", (1.0, 2.0, float("inf")), 1.0), "finite"),
    ],
)
def test_cached_checks_still_name_the_offending_item(bad: NewValue, fragment: str | None) -> None:
    service = _service()
    batch = [NewValue("vehicle/a", "speed_mps", 1.0, 1.0),
             NewValue("vehicle/a", "position", (1.0, 2.0, 3.0), 1.0), bad]
    if fragment is None:
        stored = service.assert_values(batch)
        assert stored[2].timestamp_s == 7.0 and type(stored[2].timestamp_s) is float
        return
    with pytest.raises(InvalidKnowledge) as info:
        service.assert_values(batch)
    assert fragment in str(info.value)
    assert service.store.count() == 1  # nothing of the refused batch was stored


def test_unhashable_entity_is_refused_cleanly() -> None:
    service = _service()
    odd = NewValue(["vehicle/a"], "speed_mps", 1.0, 1.0)  # type: ignore[arg-type]
    with pytest.raises(InvalidKnowledge, match="not of the form"):
        service.assert_values([odd])


def test_batch_subscription_gets_each_batch_once_with_classes() -> None:
    service = _service()
    batches: list[tuple[list[PropertyValue], list[str | None]]] = []
    per_value: list[PropertyValue] = []

    def on_batch(values: Sequence[PropertyValue], class_of: ClassOf) -> None:
        batches.append((list(values), [class_of(pv.entity) for pv in values]))

    sub = service.subscribe_batch(on_batch)
    service.subscribe(per_value.append, cls="Target")
    service.assert_values([NewValue("target/1", "type", "Target", 1.0),
                           NewValue("target/1", "name", "amphora", 1.0),
                           NewValue("vehicle/a", "speed_mps", 0.5, 1.0)])
    assert len(batches) == 1
    values, classes = batches[0]
    assert [pv.seq for pv in values] == [2, 3, 4]
    assert classes == ["Target", "Target", "SearchAUV"]
    assert [pv.prop for pv in per_value] == ["type", "name"]
    assert service.stats()["subscribers"] == 2
    sub.cancel()
    service.assert_values([NewValue("vehicle/a", "speed_mps", 0.6, 2.0)])
    assert len(batches) == 1


def test_failing_batch_subscriber_is_counted_and_the_write_stands() -> None:
    service = _service()

    def boom(values: Sequence[PropertyValue], class_of: ClassOf) -> None:
        raise RuntimeError("subscriber bug")

    service.subscribe_batch(boom)
    assert len(service.assert_values([NewValue("vehicle/a", "speed_mps", 1.0, 1.0)])) == 1
    assert service.store.count() == 2
    assert service.stats()["notify_errors"] == 1


def test_packer_output_equals_pack() -> None:
    packer = wire.Packer()
    pv = PropertyValue("target/1", "detectedBy", EntityRef("vehicle/a"), 1.0, "sauv1", 3)
    for obj in (wire.encode_pv(pv), {"ok": True, "result": [1, 2.5, "x"]}, [frozenset({"b"})]):
        assert packer.pack(obj) == wire.pack(obj)
    assert wire.decode_pv(msgpack.unpackb(packer.pack(wire.encode_pv(pv)),
                                          ext_hook=wire._ext_hook)) == pv


def test_encode_pvs_matches_encode_pv() -> None:
    pvs = [PropertyValue("vehicle/a", "position", (1.0, 2.0, 3.0), 1.0, "sauv1", 1),
           PropertyValue("target/1", "detectedBy", EntityRef("vehicle/a"), 2.0, "sauv1", 2),
           PropertyValue("target/1", "name", "x", 3.0, "sauv1", 3)]
    assert wire.encode_pvs(pvs) == [wire.encode_pv(pv) for pv in pvs]


@pytest.mark.parametrize(
    "item",
    [
        ["vehicle/a", "position", [1.0, 2.0, 3.0], 1.0, "sauv1", 1],
        ["vehicle/a", "speed_mps", 1.5, 2, "sauv1", 2],  # int timestamp -> float
        ["vehicle/a", "name", "x", 1.0, "sauv1", True],
        ["vehicle/a", "name", {"x": 1}, 1.0, "sauv1", 3],
        ["vehicle/a", "name", "x", 1.0, 7, 3],
        ["vehicle/a", "name", "x", 1.0, "sauv1"],
        ("vehicle/a", "name", "x", 1.0, "sauv1", 3),
        ["target/1", "detectedBy", EntityRef("vehicle/a"), 1.0, "sauv1", 4],
    ],
)
def test_decode_pvs_matches_decode_pv(item: object) -> None:
    fast = _outcome(lambda: wire.decode_pvs([item]))
    slow = _outcome(lambda: [wire.decode_pv(item)])
    assert fast == slow
    if fast[0] == "ok":
        assert type(fast[1][0].timestamp_s) is float  # type: ignore[index]
