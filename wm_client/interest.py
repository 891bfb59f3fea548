# Rule: what a vehicle wants to receive, as a plain value that can be matched locally
# and sent over the link. Matching needs the entity's class, which the caller supplies.
"""Interests: which classes, properties and entities a vehicle's server asks peers for."""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass

from wm_client.vocabulary import check_class, is_subclass, property_term


@dataclass(frozen=True, slots=True)
class Interest:
    """One interest pattern.

    A PropertyValue matches when its entity's class is ``cls`` or a subclass (or
    ``cls`` is None), its property is in ``props`` (or ``props`` is empty), and its
    entity id matches the shell-style ``entity_glob`` (or it is None).
    """

    cls: str | None = None
    props: tuple[str, ...] = ()
    entity_glob: str | None = None

    def __post_init__(self) -> None:
        if self.cls is not None:
            check_class(self.cls)
        for prop in self.props:
            property_term(prop)

    def matches(self, entity: str, entity_class: str | None, prop: str) -> bool:
        """True if a value of ``prop`` of ``entity`` (of ``entity_class``) is wanted."""
        if self.cls is not None and (
            entity_class is None or not is_subclass(entity_class, self.cls)
        ):
            return False
        if self.props and prop not in self.props:
            return False
        return self.entity_glob is None or fnmatch.fnmatchcase(entity, self.entity_glob)


def matches_any(
    interests: tuple[Interest, ...], entity: str, entity_class: str | None, prop: str
) -> bool:
    """True if any of ``interests`` wants this value."""
    return any(i.matches(entity, entity_class, prop) for i in interests)
