# Rule: the per-value checks of the write path, as pure functions of the vocabulary.
# Each one gives exactly the result (and raises exactly the error) of the plain checks in
# wm_client.model / wm_client.vocabulary; they only skip work for already-canonical input.
"""Fast value checks of the assert and link paths (memoised domain fits, float shortcuts)."""

from __future__ import annotations

from wm_client.model import (
    MAX_VECTOR_LEN,
    InvalidKnowledge,
    PropertyValue,
    Value,
    ValueType,
    check_entity_id,
    check_timestamp,
    check_vehicle_id,
    coerce_value,
)
from wm_client.vocabulary import CLASS_NAMES, PropertyTerm, is_subclass, property_term


def coerce_for(value: object, term: PropertyTerm) -> Value:
    """``coerce_value(value, term...)`` with fast paths for already-canonical floats and
    float vectors (same result, same errors: anything else goes to coerce_value)."""
    value_type = term.value_type
    if value_type is ValueType.VECTOR:
        if (type(value) is tuple and len(value) == term.vector_len
                and len(value) <= MAX_VECTOR_LEN):
            for component in value:
                if type(component) is not float or component - component != 0.0:
                    break
            else:
                return value
    elif value_type is ValueType.FLOAT and type(value) is float and value - value == 0.0:
        return value
    return coerce_value(value, value_type, vector_len=term.vector_len)


FITS: dict[tuple[str, str], bool] = {}
"""(class, domain) -> whether the class may carry the domain's properties; see fits()."""


def fits(cls: str, domain: str) -> bool:
    """True if entities of ``cls`` may carry properties of ``domain`` (memoised)."""
    key = (cls, domain)
    ok = FITS.get(key)
    if ok is None:
        ok = cls in CLASS_NAMES and is_subclass(cls, domain)
        FITS[key] = ok
    return ok


def valid_link_value(pv: object) -> bool:
    """True if ``pv`` (taken off the link) is a PropertyValue the data model accepts."""
    if not isinstance(pv, PropertyValue):
        return False
    try:
        check_entity_id(pv.entity)
        check_vehicle_id(pv.source)
        term = property_term(pv.prop)
        coerce_value(pv.value, term.value_type, vector_len=term.vector_len)
        check_timestamp(pv.timestamp_s)
    except InvalidKnowledge:
        return False
    return isinstance(pv.seq, int) and not isinstance(pv.seq, bool) and pv.seq > 0

