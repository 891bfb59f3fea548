# Rule: hypothesis strategies for valid knowledge and packets, shared by the sync tests.
"""Strategies generating valid PropertyValues, interests and ack entries."""

from __future__ import annotations

from hypothesis import strategies as st

from wm_client.interest import Interest
from wm_client.model import EntityRef, PropertyValue, Value, ValueType
from wm_client.vocabulary import CLASS_NAMES, PROPERTIES, PropertyTerm
from wm_server.sync.codec import AckEntry
from wm_server.sync.wire import STRING_TABLE

ROSTER = ("iauv1", "iauv2", "sauv1")
KEY = bytes(range(32))

entity_ids = st.one_of(
    st.builds(lambda k, n: f"{k}/{n}", st.sampled_from(["target", "task", "vehicle", "mission"]),
              st.integers(0, 10**6)),
    st.builds(lambda n: f"vehicle/{n}", st.sampled_from(ROSTER)),
    st.from_regex(r"\A[a-z][a-z0-9_-]{0,8}/[A-Za-z0-9_.-]{1,12}\Z"),
)
finite = st.floats(allow_nan=False, allow_infinity=False)
timestamps = st.floats(-1e6, 1e7, allow_nan=False)


def value_for(term: PropertyTerm) -> st.SearchStrategy[Value]:
    """Valid values of ``term``."""
    vt = term.value_type
    if vt is ValueType.BOOL:
        return st.booleans()
    if vt is ValueType.INT:
        return st.integers(-(2**70), 2**70)
    if vt is ValueType.FLOAT:
        return finite
    if vt is ValueType.STRING:
        return st.one_of(st.sampled_from(STRING_TABLE), st.text(max_size=40))
    if vt is ValueType.REF:
        return entity_ids.map(EntityRef)
    n = term.vector_len
    return st.lists(st.one_of(finite, st.floats(-1e4, 1e4)), min_size=n or 0,
                    max_size=n or 16).map(tuple)


@st.composite
def property_values(draw: st.DrawFn, source: str = "sauv1") -> PropertyValue:
    """A valid PropertyValue from ``source``."""
    term = draw(st.sampled_from(PROPERTIES))
    return PropertyValue(draw(entity_ids), term.name, draw(value_for(term)), draw(timestamps),
                         source, draw(st.integers(0, 2**40)))


interests = st.builds(
    Interest,
    st.one_of(st.none(), st.sampled_from(sorted(CLASS_NAMES))),
    st.lists(st.sampled_from([p.name for p in PROPERTIES]), max_size=4, unique=True).map(tuple),
    st.one_of(st.none(), st.text(max_size=20)),
)
acks = st.builds(AckEntry, st.sampled_from(ROSTER), st.integers(0, 2**40),
                 st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1))
