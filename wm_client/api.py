# Rule: the one interface planners and allocators use to touch knowledge. Two
# implementations: LocalClient (in-process, for the simulated driver) and
# ZenohClient (a vehicle's server over Zenoh). Planner code is written against this.
"""The world-model client interface shared by the live and simulated drivers."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from wm_client.interest import Interest
from wm_client.model import NewValue, PropertyValue


@dataclass(frozen=True, slots=True)
class EntityState:
    """An entity, its most specific class, and the latest value of each of its properties."""

    entity: str
    cls: str
    latest: Mapping[str, PropertyValue] = field(default_factory=dict)


class WorldModelError(Exception):
    """Base of every error the client raises."""


class RequestRejected(WorldModelError):
    """The server refused a request; ``reason`` says why (the caller's fault)."""

    def __init__(self, reason: str, code: str = "bad_request") -> None:
        super().__init__(f"{code}: {reason}")
        self.reason = reason
        self.code = code


class ServerUnreachable(WorldModelError):
    """No world-model server answered at the endpoint."""


class RequestTimeout(WorldModelError):
    """The server did not answer within the timeout."""


class WorldModel(Protocol):
    """What a planner can do with its own vehicle's world model."""

    @property
    def vehicle(self) -> str:
        """The id of the vehicle whose server this is."""
        ...

    def assert_values(self, values: Sequence[NewValue]) -> list[PropertyValue]:
        """Store new PropertyValues atomically; return them with source and seq."""
        ...

    def latest(self, entity: str, prop: str) -> PropertyValue | None:
        """The newest value of an Attribute (by timestamp, then source, then seq)."""
        ...

    def history(
        self, entity: str, prop: str, start_s: float | None = None, end_s: float | None = None
    ) -> list[PropertyValue]:
        """All values of an Attribute with start_s <= timestamp_s <= end_s, oldest first."""
        ...

    def entities(self, cls: str) -> list[EntityState]:
        """Every entity of ``cls`` or a subclass, with its latest values."""
        ...

    def sparql(self, query: str) -> list[dict[str, Any]]:
        """Run a read-only SPARQL SELECT; one dict per solution, variable -> value."""
        ...

    def declare_interest(self, interests: Sequence[Interest]) -> None:
        """Replace what this vehicle's server asks its peers to send it."""
        ...

    def stats(self) -> dict[str, Any]:
        """Counters of the server: stored values, packets, peers heard from, uptime."""
        ...
