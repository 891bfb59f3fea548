# Rule: how one piece of knowledge looks on the link, as msgpack-ready Python objects.
# Ontology terms travel as indexes into wm_client.vocabulary, entity ids as small ints,
# numbers quantised to a documented resolution. Encoding and decoding are exact inverses
# on quantised values; decoding validates everything and raises WireError, never more.
"""Compact wire forms of entity ids, classes, properties, values and timestamps."""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

from wm_client.model import EntityRef, InvalidKnowledge, Value, ValueType, check_entity_id
from wm_client.vocabulary import (
    CAPABILITIES,
    CLASSES,
    CLASSIFICATIONS,
    PROPERTIES,
    PropertyTerm,
)

# Entity kinds with a numeric short form: code = name * KIND_SLOTS + kind index.
KINDS: tuple[str, ...] = ("vehicle", "target", "task", "mission")
KIND_SLOTS = 8
# Strings that travel as an index (class names, classifications, usual states).
STRING_TABLE: tuple[str, ...] = (
    *(c.name for c in CLASSES),
    *CLASSIFICATIONS,
    *CAPABILITIES,
    "idle", "transit", "inspecting", "done", "open", "assigned", "running", "complete",
    "efficient", "greedy", "searching", "returning", "main",
    "search inspection", "inspection classification", "search inspection classification",
)
_STRING_INDEX = {s: i for i, s in enumerate(STRING_TABLE)}
_CLASS_INDEX = {c.name: i for i, c in enumerate(CLASSES)}
PROPERTY_INDEX = {p.name: i for i, p in enumerate(PROPERTIES)}

TIME_RESOLUTION_S = 0.01  # timestamps travel in units of 10 ms
POSITION_RESOLUTION_M = 0.01  # vectors in metres travel in units of 1 cm
NUMBER_RESOLUTION = 0.001  # other floats and vector components travel in units of 1e-3
_TIME_SCALE = 100
_POSITION_SCALE = 100
_NUMBER_SCALE = 1000
_MAX_SCALED = 2**53  # beyond this a number travels as a float64, unquantised
_INT64_MIN, _UINT64_MAX = -(2**63), 2**64 - 1
_INT_TEXT = re.compile(r"-?[0-9]+")
WireObject = None | bool | int | float | str | list["WireObject"]


class WireError(ValueError):
    """Something cannot be put on, or read from, the link in its wire form."""


def _numeric_name(name: str) -> int | None:
    if name.isascii() and name.isdigit() and (name == "0" or not name.startswith("0")):
        number = int(name)
        if number < 2**58:
            return number
    return None


def encode_entity(entity: str, roster: Sequence[str]) -> int | str:
    """The wire form of an entity id: an int for known kinds with numeric names or roster
    vehicles, the id itself otherwise."""
    kind, _, name = entity.partition("/")
    if kind in KINDS:
        number = _numeric_name(name)
        if number is not None:
            return number * KIND_SLOTS + KINDS.index(kind)
        if kind == "vehicle" and name in roster:
            return -1 - roster.index(name)
    return entity


def decode_entity(code: object, roster: Sequence[str]) -> str:
    """The entity id of a wire form; WireError if it is not one."""
    if isinstance(code, bool):
        raise WireError("entity code is a bool")
    if isinstance(code, int):
        if code < 0:
            index = -1 - code
            if index >= len(roster):
                raise WireError(f"entity code {code} names no roster vehicle")
            return "vehicle/" + roster[index]
        kind_index = code % KIND_SLOTS
        if kind_index >= len(KINDS):
            raise WireError(f"entity code {code} has no kind")
        return check_entity_id(f"{KINDS[kind_index]}/{code // KIND_SLOTS}")
    if isinstance(code, str):
        try:
            return check_entity_id(code)
        except InvalidKnowledge as exc:
            raise WireError(str(exc)) from None
    raise WireError(f"entity code of type {type(code).__name__}")


def encode_class(cls: str | None) -> int | None:
    """A class name as its index in CLASSES (None stays None)."""
    return None if cls is None else _CLASS_INDEX[cls]


def decode_class(code: object) -> str | None:
    """The class name of an index in CLASSES; WireError otherwise."""
    if code is None:
        return None
    if isinstance(code, int) and not isinstance(code, bool) and 0 <= code < len(CLASSES):
        return CLASSES[code].name
    raise WireError(f"bad class code {code!r}")


def decode_property(code: object) -> PropertyTerm:
    """The PropertyTerm of an index in PROPERTIES; WireError otherwise."""
    if isinstance(code, int) and not isinstance(code, bool) and 0 <= code < len(PROPERTIES):
        return PROPERTIES[code]
    raise WireError(f"bad property code {code!r}")


def encode_time(timestamp_s: float) -> int:
    """A timestamp in units of TIME_RESOLUTION_S."""
    if not math.isfinite(timestamp_s) or abs(timestamp_s) * _TIME_SCALE >= 2**62:
        raise WireError(f"timestamp {timestamp_s!r} out of the wire range")
    return round(timestamp_s * _TIME_SCALE)


def decode_time(units: int) -> float:
    """The timestamp of a count of TIME_RESOLUTION_S units."""
    return units / _TIME_SCALE


def _encode_number(x: float, scale: int) -> int | float:
    scaled = x * scale
    if abs(scaled) < _MAX_SCALED:
        return round(scaled)
    return float(x)


def _decode_number(obj: object, scale: int) -> float:
    if isinstance(obj, bool):
        raise WireError("number is a bool")
    if isinstance(obj, int):
        return obj / scale
    if isinstance(obj, float) and math.isfinite(obj):
        return obj
    raise WireError(f"bad number {obj!r}")


def _vector_scale(term: PropertyTerm) -> int:
    return _POSITION_SCALE if term.unit == "m" else _NUMBER_SCALE


def encode_value(term: PropertyTerm, value: Value, roster: Sequence[str]) -> WireObject:
    """The wire form of a value of ``term`` (quantised as documented)."""
    vt = term.value_type
    if vt is ValueType.BOOL and isinstance(value, bool):
        return value
    if vt is ValueType.INT and isinstance(value, int) and not isinstance(value, bool):
        return value if _INT64_MIN <= value <= _UINT64_MAX else str(value)
    if vt is ValueType.FLOAT and isinstance(value, int | float) and not isinstance(value, bool):
        return _encode_number(float(value), _NUMBER_SCALE)
    if vt is ValueType.STRING and isinstance(value, str):
        index = _STRING_INDEX.get(value)
        return value if index is None else index
    if vt is ValueType.REF and isinstance(value, EntityRef):
        return encode_entity(value.id, roster)
    if vt is ValueType.VECTOR and isinstance(value, tuple):
        scale = _vector_scale(term)
        return [_encode_number(float(c), scale) for c in value]
    raise WireError(f"value {value!r} is not a {vt.value} for {term.name}")


def decode_value(term: PropertyTerm, obj: object, roster: Sequence[str]) -> Value:
    """The value of ``term`` a wire form stands for; WireError if it is not a valid one."""
    vt = term.value_type
    if vt is ValueType.BOOL and isinstance(obj, bool):
        return obj
    if vt is ValueType.INT and not isinstance(obj, bool):
        if isinstance(obj, int):
            return obj
        if isinstance(obj, str) and len(obj) <= 40 and _INT_TEXT.fullmatch(obj):
            return int(obj)
    if vt is ValueType.FLOAT and not isinstance(obj, bool) and isinstance(obj, int | float):
        return _decode_number(obj, _NUMBER_SCALE)
    if vt is ValueType.STRING:
        if isinstance(obj, str):
            return obj
        if isinstance(obj, int) and not isinstance(obj, bool) and 0 <= obj < len(STRING_TABLE):
            return STRING_TABLE[obj]
    if vt is ValueType.REF:
        return EntityRef(decode_entity(obj, roster))
    if vt is ValueType.VECTOR and isinstance(obj, list):
        if term.vector_len is not None and len(obj) != term.vector_len:
            raise WireError(f"{term.name} needs {term.vector_len} components, got {len(obj)}")
        if len(obj) > 16:
            raise WireError("vector too long")
        scale = _vector_scale(term)
        return tuple(_decode_number(c, scale) for c in obj)
    raise WireError(f"bad wire value {obj!r} for {term.name} ({vt.value})")


def quantise_value(term: PropertyTerm, value: Value) -> Value:
    """The value a receiver stores for ``value`` of ``term`` (the wire resolution applied)."""
    return decode_value(term, encode_value(term, value, ()), ())


def quantise_time(timestamp_s: float) -> float:
    """The timestamp a receiver stores for ``timestamp_s``."""
    return decode_time(encode_time(timestamp_s))
