# Rule: what an executor tells its vehicle to do, as frozen values. The vehicle simulator
# (or a real vehicle's controller) executes them; nothing here acts.
"""The actions an inspection executor returns."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeAlias


@dataclass(frozen=True, slots=True)
class GoTo:
    """Travel towards ``target`` (an entity id such as ``"target/3"``) at ``position``."""

    target: str
    position: tuple[float, ...]


@dataclass(frozen=True, slots=True)
class Inspect:
    """Stay at ``target`` and inspect it; then call ``complete_inspection``."""

    target: str


@dataclass(frozen=True, slots=True)
class Idle:
    """Nothing to do: hold station."""


Action: TypeAlias = GoTo | Inspect | Idle
