# Rule: the world model's data model as plain values. Every piece of knowledge is an
# immutable PropertyValue of an Attribute (entity + property); nothing here does I/O.
"""Values, PropertyValues and the checks every writer of knowledge must pass.

A *PropertyValue* is one timestamped value of one *Attribute* (an entity's property).
It is identified by ``(source, seq)``: the vehicle that wrote it and that vehicle's
sequence number. Merging PropertyValues from several vehicles is a set union, so
duplicates and reordering are harmless.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from enum import StrEnum
from typing import TypeAlias


@dataclass(frozen=True, slots=True, order=True)
class EntityRef:
    """A reference to an entity by its id (``"target/7"``), used as a value."""

    id: str

    def __post_init__(self) -> None:
        check_entity_id(self.id)


Vector: TypeAlias = tuple[float, ...]
Value: TypeAlias = bool | int | float | str | EntityRef | Vector


class ValueType(StrEnum):
    """The value types an Attribute can hold."""

    BOOL = "bool"
    INT = "int"
    FLOAT = "float"
    STRING = "string"
    REF = "ref"
    VECTOR = "vector"


@dataclass(frozen=True, slots=True)
class AttributeKey:
    """An Attribute: one property of one entity."""

    entity: str
    prop: str


@dataclass(frozen=True, slots=True)
class NewValue:
    """A value a client wants to assert; the server gives it a source and a sequence."""

    entity: str
    prop: str
    value: Value
    timestamp_s: float


@dataclass(frozen=True, slots=True)
class PropertyValue:
    """One stored, immutable, timestamped value of an Attribute."""

    entity: str
    prop: str
    value: Value
    timestamp_s: float
    source: str
    seq: int

    @property
    def key(self) -> AttributeKey:
        """The Attribute this value belongs to."""
        return AttributeKey(self.entity, self.prop)

    @property
    def fact_id(self) -> tuple[str, int]:
        """The identity of this PropertyValue across the team."""
        return (self.source, self.seq)


class InvalidKnowledge(ValueError):
    """A value, id or request that breaks the data model; the message says what is wrong."""


# Matched with fullmatch: `$` alone would accept a trailing newline ("target/7\n").
_ENTITY_ID = re.compile(r"[a-z][a-z0-9_-]{0,31}/[A-Za-z0-9_.-]{1,64}")
_VEHICLE_ID = re.compile(r"[A-Za-z][A-Za-z0-9_-]{0,31}")
MAX_STRING_CHARS = 4096
MAX_VECTOR_LEN = 16
INT_RANGE = range(-(2**63), 2**63)
"""Ints a value may hold: what msgpack, the RDF store (xsd:integer is 64-bit there) and
every client can carry. The link could carry more; a peer's larger int is refused."""


def check_entity_id(entity: str) -> str:
    """Return ``entity`` if it is a valid id like ``"target/7"``; raise otherwise."""
    if not isinstance(entity, str) or not _ENTITY_ID.fullmatch(entity):
        raise InvalidKnowledge(
            f"entity id {entity!r} is not of the form '<kind>/<name>' "
            "(lower-case kind, then letters, digits, '_', '.', '-')"
        )
    return entity


def check_vehicle_id(vehicle: str) -> str:
    """Return ``vehicle`` if it is a valid vehicle id like ``"iauv1"``; raise otherwise."""
    if not isinstance(vehicle, str) or not _VEHICLE_ID.fullmatch(vehicle):
        raise InvalidKnowledge(
            f"vehicle id {vehicle!r} must start with a letter and hold only letters, "
            "digits, '_' or '-' (at most 32 characters)"
        )
    return vehicle


def check_timestamp(timestamp_s: float) -> float:
    """Return a finite float timestamp; raise on NaN, infinity or a non-number."""
    if isinstance(timestamp_s, bool) or not isinstance(timestamp_s, int | float):
        raise InvalidKnowledge(f"timestamp_s must be a number, not {type(timestamp_s).__name__}")
    if not math.isfinite(timestamp_s):
        raise InvalidKnowledge(f"timestamp_s must be finite, got {timestamp_s!r}")
    return float(timestamp_s)


def coerce_value(value: object, value_type: ValueType, *, vector_len: int | None = None) -> Value:
    """Check ``value`` against ``value_type`` and return it in canonical form.

    Ints are accepted where floats are expected; lists where vectors are; strings
    where references are (``"target/7"``). NaN and infinity are refused.
    """
    if value_type is ValueType.BOOL:
        if isinstance(value, bool):
            return value
    elif value_type is ValueType.INT:
        if isinstance(value, int) and not isinstance(value, bool):
            if value not in INT_RANGE:
                raise InvalidKnowledge(f"int value must fit in a signed 64-bit integer, got "
                                       f"{value}")
            return value
    elif value_type is ValueType.FLOAT:
        if isinstance(value, int | float) and not isinstance(value, bool):
            if not math.isfinite(value):
                raise InvalidKnowledge(f"float value must be finite, got {value!r}")
            return float(value)
    elif value_type is ValueType.STRING:
        if isinstance(value, str):
            if len(value) > MAX_STRING_CHARS:
                raise InvalidKnowledge(f"string value longer than {MAX_STRING_CHARS} characters")
            return value
    elif value_type is ValueType.REF:
        if isinstance(value, EntityRef):
            return value
        if isinstance(value, str):
            return EntityRef(value)
    elif value_type is ValueType.VECTOR and isinstance(value, list | tuple):
        if vector_len is not None and len(value) != vector_len:
            raise InvalidKnowledge(f"vector must have {vector_len} components, got {len(value)}")
        if len(value) > MAX_VECTOR_LEN:
            raise InvalidKnowledge(f"vector longer than {MAX_VECTOR_LEN} components")
        out: list[float] = []
        for component in value:
            if isinstance(component, bool) or not isinstance(component, int | float):
                raise InvalidKnowledge("vector components must be numbers")
            if not math.isfinite(component):
                raise InvalidKnowledge(f"vector components must be finite, got {component!r}")
            out.append(float(component))
        return tuple(out)
    raise InvalidKnowledge(f"expected a {value_type.value} value, got {type(value).__name__}")
