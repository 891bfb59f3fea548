# Rule: the msgpack encoding is lossless for every value the data model allows.
"""Round trips of values, PropertyValues and EntityStates through wm_client.wire."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from wm_client import wire
from wm_client.api import EntityState
from wm_client.model import EntityRef, InvalidKnowledge, PropertyValue

finite = st.floats(allow_nan=False, allow_infinity=False)
values = st.one_of(
    st.booleans(), st.integers(-(2**63), 2**63 - 1), finite, st.text(max_size=50),
    st.from_regex(r"[a-z]{1,8}/[A-Za-z0-9_.-]{1,12}", fullmatch=True).map(EntityRef),
    st.lists(finite, max_size=16).map(tuple),
)


@given(value=values, timestamp_s=finite, seq=st.integers(1, 2**62))
def test_property_value_round_trip(value: object, timestamp_s: float, seq: int) -> None:
    pv = PropertyValue("target/7", "name", value, timestamp_s, "sauv1", seq)  # type: ignore[arg-type]
    back = wire.decode_pv(wire.unpack(wire.pack(wire.encode_pv(pv))))
    assert back == pv
    assert type(back.value) is type(pv.value)


def test_entity_state_round_trip() -> None:
    pv = PropertyValue("target/7", "type", "Target", 1.0, "sauv1", 1)
    state = EntityState("target/7", "Target", {"type": pv})
    assert wire.decode_entity_state(wire.unpack(wire.pack(wire.encode_entity_state(state)))) \
        == state


@pytest.mark.parametrize("raw", [
    [1, 2, 3], ["target/7", "name", "x", 1.0, "sauv1"], ["target/7", "name", "x", 1.0, "s", 1.5],
    ["target/7", "name", {"a": 1}, 1.0, "sauv1", 1], "pv",
])
def test_malformed_property_values_are_refused(raw: object) -> None:
    with pytest.raises(InvalidKnowledge):
        wire.decode_pv(raw)


def test_unpack_limits_size() -> None:
    with pytest.raises(InvalidKnowledge, match="exceeds"):
        wire.unpack(wire.pack("x" * 100), max_bytes=50)
