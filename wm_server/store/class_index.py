# Rule: which entity is of which class, kept from each entity's latest `type` value, with
# subclass reasoning from the vocabulary. Both stores keep one; the caller holds its lock.
"""ClassIndex: entity -> most specific class, class -> entities, for both stores."""

from __future__ import annotations

from wm_client.model import PropertyValue
from wm_client.vocabulary import CLASS_NAMES, subclasses


class ClassIndex:
    """The class of every entity whose ``type`` is known, and the members of each class."""

    def __init__(self) -> None:
        self._class_of: dict[str, str] = {}
        self._members: dict[str, set[str]] = {}

    def note_latest_type(self, latest: PropertyValue) -> None:
        """Record ``latest`` (an entity's newest ``type`` value) as its class."""
        cls = latest.value
        if not isinstance(cls, str):
            return
        old = self._class_of.get(latest.entity)
        if old == cls:
            return
        if old is not None:
            self._members[old].discard(latest.entity)
        self._class_of[latest.entity] = cls
        self._members.setdefault(cls, set()).add(latest.entity)

    def class_of(self, entity: str) -> str | None:
        """The entity's most specific class, if known."""
        return self._class_of.get(entity)

    def entities_of(self, cls: str) -> list[str]:
        """Ids of entities whose class is ``cls`` or a subclass, sorted."""
        names = subclasses(cls) if cls in CLASS_NAMES else (cls,)
        found: set[str] = set()
        for name in names:
            found.update(self._members.get(name, ()))
        return sorted(found)
