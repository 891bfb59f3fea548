# Rule: how one piece of knowledge looks on the link, as bytes. Ontology terms travel as
# indexes into wm_client.vocabulary, entity ids as small varints, numbers quantised to a
# documented resolution. Encoding and decoding are exact inverses on quantised values;
# decoding validates everything and raises WireError, never anything else.
"""Compact wire forms of entity ids, classes, properties, values and timestamps."""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

from wm_client.model import EntityRef, InvalidKnowledge, Value, ValueType, check_entity_id
from wm_client.vocabulary import (
    CAPABILITIES,
    CLASSES,
    CLASSIFICATIONS,
    PROPERTIES,
    PropertyTerm,
)
from wm_server.sync.varint import (
    MAX_VARINT_BYTES,
    ByteReader,
    WireError,
    svarint_bytes,
    uvarint_bytes,
)

# Entity kinds with a numeric short form: code = (name * 4 + kind index) * 4 + TAG_NUMERIC.
KINDS: tuple[str, ...] = ("vehicle", "target", "task", "mission")
_KIND_SLOTS = 4
_TAG_NUMERIC, _TAG_ROSTER, _TAG_TEXT = 0, 1, 2
_TAG_BITS = 2
# Strings that travel as an index (class names, classifications, usual states).
STRING_TABLE: tuple[str, ...] = (
    *(c.name for c in CLASSES),
    *CLASSIFICATIONS,
    *CAPABILITIES,
    "idle", "transit", "inspecting", "done", "open", "assigned", "running", "complete",
    "efficient", "greedy", "searching", "returning", "main",
    "search inspection", "inspection classification", "search inspection classification",
    "search allocation", "inspection classification allocation",
)
_STRING_INDEX = {s: i for i, s in enumerate(STRING_TABLE)}
_CLASS_INDEX = {c.name: i for i, c in enumerate(CLASSES)}
PROPERTY_INDEX = {p.name: i for i, p in enumerate(PROPERTIES)}

TIME_RESOLUTION_S = 0.01  # timestamps travel in units of 10 ms
MAX_TIME_S = 1e16
"""Timestamps the link carries lie strictly within +-MAX_TIME_S (encode_time's limit is
2^62 units, 4.6e16 s; the margin keeps float rounding away from it). The API refuses
others: a value the link cannot carry would be stored here and never reach a peer."""
POSITION_RESOLUTION_M = 0.01  # vectors in metres travel in units of 1 cm
NUMBER_RESOLUTION = 0.001  # other floats and vector components travel in units of 1e-3
_TIME_SCALE = 100
_POSITION_SCALE = 100
_NUMBER_SCALE = 1000
_MAX_SCALED = 2**53  # beyond this a number travels as a float64, unquantised
_MAX_VECTOR = 16
_MAX_INT_BITS = MAX_VARINT_BYTES * 7 - 2
_FLOAT64 = struct.Struct(">d")

__all__ = ["WireError"]


def _numeric_name(name: str) -> int | None:
    if name.isascii() and name.isdigit() and (name == "0" or not name.startswith("0")):
        number = int(name)
        if number < 2**58:
            return number
    return None


def entity_code(entity: str, roster: Sequence[str]) -> tuple[int, bytes]:
    """The wire form of an entity id: a code, and the id's text when the code says so.

    Known kinds with a canonical decimal name and roster vehicles are a small number;
    anything else is tagged text (the code holds its length).
    """
    kind, _, name = entity.partition("/")
    if kind in KINDS:
        number = _numeric_name(name)
        if number is not None:
            return ((number * _KIND_SLOTS + KINDS.index(kind)) << _TAG_BITS) | _TAG_NUMERIC, b""
        if kind == "vehicle" and name in roster:
            return (roster.index(name) << _TAG_BITS) | _TAG_ROSTER, b""
    text = entity.encode("utf-8")
    return (len(text) << _TAG_BITS) | _TAG_TEXT, text


def read_entity(code: int, reader: ByteReader, roster: Sequence[str]) -> str:
    """The entity id of a code (reading its text from ``reader`` if tagged text)."""
    tag, rest = code & ((1 << _TAG_BITS) - 1), code >> _TAG_BITS
    if tag == _TAG_NUMERIC:
        try:
            return check_entity_id(f"{KINDS[rest % _KIND_SLOTS]}/{rest // _KIND_SLOTS}")
        except InvalidKnowledge as exc:
            raise WireError(str(exc)) from None
    if tag == _TAG_ROSTER:
        if rest >= len(roster):
            raise WireError(f"entity code names roster vehicle {rest}, outside the roster")
        return "vehicle/" + roster[rest]
    if tag == _TAG_TEXT:
        if rest > reader.remaining:
            raise WireError("entity id longer than the packet")
        text = reader.text(rest)
        try:
            return check_entity_id(text)
        except InvalidKnowledge as exc:
            raise WireError(str(exc)) from None
    raise WireError(f"entity code {code} has an unknown tag")


def encode_entity(entity: str, roster: Sequence[str]) -> bytes:
    """An entity id as a varint code (and its text if it has no short form)."""
    code, text = entity_code(entity, roster)
    return uvarint_bytes(code) + text


def decode_entity(reader: ByteReader, roster: Sequence[str]) -> str:
    """Read an entity id written by :func:`encode_entity`."""
    return read_entity(reader.uvarint(), reader, roster)


def encode_class(cls: str | None) -> int:
    """A class name as 1 + its index in CLASSES (0 for None)."""
    return 0 if cls is None else _CLASS_INDEX[cls] + 1


def decode_class(code: int) -> str | None:
    """The class name of :func:`encode_class`'s code; WireError otherwise."""
    if code == 0:
        return None
    if 0 < code <= len(CLASSES):
        return CLASSES[code - 1].name
    raise WireError(f"bad class code {code!r}")


def decode_property(index: int) -> PropertyTerm:
    """The PropertyTerm of an index in PROPERTIES; WireError otherwise."""
    if 0 <= index < len(PROPERTIES):
        return PROPERTIES[index]
    raise WireError(f"bad property code {index!r}")


def encode_time(timestamp_s: float) -> int:
    """A timestamp in units of TIME_RESOLUTION_S."""
    if not math.isfinite(timestamp_s) or abs(timestamp_s) * _TIME_SCALE >= 2**62:
        raise WireError(f"timestamp {timestamp_s!r} out of the wire range")
    return round(timestamp_s * _TIME_SCALE)


def decode_time(units: int) -> float:
    """The timestamp of a count of TIME_RESOLUTION_S units."""
    return units / _TIME_SCALE


def _scale(term: PropertyTerm) -> int:
    """Vectors in metres travel in cm; every other number in units of 1e-3."""
    if term.value_type is ValueType.VECTOR and term.unit == "m":
        return _POSITION_SCALE
    return _NUMBER_SCALE


def _numbers(term: PropertyTerm, value: Value) -> list[float] | None:
    """The floats of a FLOAT or VECTOR value, or None for other types."""
    vt = term.value_type
    if vt is ValueType.FLOAT and isinstance(value, int | float) and not isinstance(value, bool):
        return [float(value)]
    if vt is ValueType.VECTOR and isinstance(value, tuple):
        if len(value) > _MAX_VECTOR or (term.vector_len is not None
                                        and len(value) != term.vector_len):
            raise WireError(f"{term.name} vector of {len(value)} components")
        return [float(c) for c in value]
    return None


def encode_payload(term: PropertyTerm, value: Value, roster: Sequence[str]) -> tuple[bool, bytes]:
    """The wire form of a value of ``term``: (numbers travel as raw float64, bytes).

    Numbers are quantised to ``_scale(term)`` units unless one of them is beyond 2^53
    units; then every number of the value travels as an exact float64.
    """
    vt = term.value_type
    numbers = _numbers(term, value)
    if numbers is not None:
        scale = _scale(term)
        head = uvarint_bytes(len(numbers)) if vt is ValueType.VECTOR and (
            term.vector_len is None) else b""
        if all(abs(x * scale) < _MAX_SCALED for x in numbers):
            return False, head + b"".join(svarint_bytes(round(x * scale)) for x in numbers)
        if not all(math.isfinite(x) for x in numbers):
            raise WireError(f"non-finite number in {term.name}")
        return True, head + b"".join(_FLOAT64.pack(x) for x in numbers)
    if vt is ValueType.BOOL and isinstance(value, bool):
        return False, b"\x01" if value else b"\x00"
    if vt is ValueType.INT and isinstance(value, int) and not isinstance(value, bool):
        if value.bit_length() > _MAX_INT_BITS:
            raise WireError(f"integer {value} too large for the link")
        return False, svarint_bytes(value)
    if vt is ValueType.STRING and isinstance(value, str):
        index = _STRING_INDEX.get(value)
        if index is not None:
            return False, uvarint_bytes(index << 1)
        text = value.encode("utf-8")
        return False, uvarint_bytes((len(text) << 1) | 1) + text
    if vt is ValueType.REF and isinstance(value, EntityRef):
        return False, encode_entity(value.id, roster)
    raise WireError(f"value {value!r} is not a {vt.value} for {term.name}")


def _read_number(reader: ByteReader, scale: int, raw: bool) -> float:
    if raw:
        x = float(_FLOAT64.unpack(reader.raw(8))[0])
        if not math.isfinite(x):
            raise WireError("non-finite float on the link")
        return x
    return reader.svarint() / scale


def decode_payload(term: PropertyTerm, raw: bool, reader: ByteReader,
                   roster: Sequence[str]) -> Value:
    """Read the value of ``term`` that :func:`encode_payload` wrote."""
    vt = term.value_type
    if raw and vt not in (ValueType.FLOAT, ValueType.VECTOR):
        raise WireError(f"raw-number flag on a {vt.value} value")
    if vt is ValueType.FLOAT:
        return _read_number(reader, _NUMBER_SCALE, raw)
    if vt is ValueType.VECTOR:
        n = term.vector_len
        if n is None:
            n = reader.uvarint()
            if n > _MAX_VECTOR:
                raise WireError("vector too long")
        scale = _scale(term)
        return tuple(_read_number(reader, scale, raw) for _ in range(n))
    if vt is ValueType.BOOL:
        b = reader.byte()
        if b > 1:
            raise WireError(f"bad bool byte {b}")
        return b == 1
    if vt is ValueType.INT:
        return reader.svarint(MAX_VARINT_BYTES)
    if vt is ValueType.STRING:
        code = reader.uvarint()
        if not code & 1:
            index = code >> 1
            if index >= len(STRING_TABLE):
                raise WireError(f"string index {index} outside the table")
            return STRING_TABLE[index]
        if code >> 1 > reader.remaining:
            raise WireError("string longer than the packet")
        return reader.text(code >> 1)
    return EntityRef(decode_entity(reader, roster))


def quantise_value(term: PropertyTerm, value: Value) -> Value:
    """The value a receiver stores for ``value`` of ``term`` (the wire resolution applied)."""
    raw, data = encode_payload(term, value, ())
    return decode_payload(term, raw, ByteReader(data), ())


def quantise_time(timestamp_s: float) -> float:
    """The timestamp a receiver stores for ``timestamp_s``."""
    return decode_time(encode_time(timestamp_s))
