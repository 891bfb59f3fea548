# Rule: which of this vehicle's own values are still worth offering to peers. RELIABLE
# values always are; a LATEST value only while it is the newest of its attribute (by
# timestamp, source, seq, as the store orders them), so a superseded one leaves unsent.
"""The set of own values the sync core offers, kept up to date as values are stored."""

from __future__ import annotations

from dataclasses import dataclass, field

from wm_client.model import AttributeKey, PropertyValue
from wm_client.vocabulary import PROPERTIES_BY_NAME, Delivery

FactId = tuple[str, int]


def order_key(value: PropertyValue) -> tuple[float, str, int]:
    """How the store orders values of one attribute: newest is the greatest."""
    return (value.timestamp_s, value.source, value.seq)


@dataclass(slots=True)
class IndexChange:
    """Facts that became candidates, and facts that stopped being candidates."""

    added: list[PropertyValue] = field(default_factory=list)
    removed: list[FactId] = field(default_factory=list)


class SendIndex:
    """Own values worth offering (``candidates``), by fact id and by entity."""

    def __init__(self, vehicle: str) -> None:
        self.vehicle = vehicle
        self.latest: dict[AttributeKey, PropertyValue] = {}
        self.candidates: dict[FactId, PropertyValue] = {}
        self.by_entity: dict[str, set[FactId]] = {}

    def _add_candidate(self, value: PropertyValue, change: IndexChange) -> None:
        self.candidates[value.fact_id] = value
        self.by_entity.setdefault(value.entity, set()).add(value.fact_id)
        change.added.append(value)

    def _remove_candidate(self, value: PropertyValue, change: IndexChange) -> None:
        if self.candidates.pop(value.fact_id, None) is not None:
            facts = self.by_entity.get(value.entity)
            if facts is not None:
                facts.discard(value.fact_id)
                if not facts:
                    del self.by_entity[value.entity]
            change.removed.append(value.fact_id)

    def add(self, value: PropertyValue, change: IndexChange) -> None:
        """Take note of a stored value (own or a peer's); record what changed in ``change``."""
        term = PROPERTIES_BY_NAME.get(value.prop)
        if term is None:
            return
        key = value.key
        current = self.latest.get(key)
        newest = current is None or order_key(value) > order_key(current)
        if newest:
            self.latest[key] = value
        own = value.source == self.vehicle
        if term.delivery is Delivery.RELIABLE:
            if own and value.fact_id not in self.candidates:
                self._add_candidate(value, change)
            return
        if not newest:
            return
        if current is not None:
            self._remove_candidate(current, change)
        if own:
            self._add_candidate(value, change)
