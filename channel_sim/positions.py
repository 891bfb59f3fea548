# Rule: where the vehicles are, as the sea knows it. The range-dependent channel asks a
# position source ``(vehicle, now_s) -> point | None``; the simulator answers from the
# true kinematics, the live proxy from a table of the positions the vehicles report.
"""Position sources for the range-dependent channel model."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

Point = tuple[float, float, float]
PositionOf = Callable[[str, float], Point | None]
"""``positions(vehicle, now_s)``: the vehicle's (east, north, depth) in metres, or None
when it is not known."""


def as_point(value: object) -> Point | None:
    """``value`` as a finite 3-vector of floats, or None if it is not one."""
    if not isinstance(value, Sequence) or isinstance(value, str | bytes) or len(value) != 3:
        return None
    out: list[float] = []
    for c in value:
        if isinstance(c, bool) or not isinstance(c, int | float) or not math.isfinite(c):
            return None
        out.append(float(c))
    return (out[0], out[1], out[2])


class PositionTable:
    """The latest reported position of each vehicle (the live proxy's view of the sea).

    ``update`` keeps a report unless it is older than the one held (one with the same
    timestamp replaces it), so reports that arrive out of order never move a vehicle back
    in time. Positions given at construction rank below every report. Not thread-safe:
    the proxy updates and reads it from its one loop thread.
    """

    def __init__(self, initial: Mapping[str, Point] | None = None) -> None:
        self._positions: dict[str, tuple[Point, float]] = {}
        for vehicle, point in (initial or {}).items():
            checked = as_point(point)
            if checked is None:
                raise ValueError(f"position of {vehicle!r} must be 3 finite numbers, "
                                 f"got {point!r}")
            self._positions[vehicle] = (checked, -math.inf)
        self.updates = 0
        self.rejected = 0

    def update(self, vehicle: str, position_m: object, timestamp_s: float) -> bool:
        """Record ``vehicle`` at ``position_m`` as of ``timestamp_s``. False if the
        position or the timestamp is malformed (counted in ``rejected``) or the report is
        older than the one held (not counted: reordering is normal on the link)."""
        point = as_point(position_m)
        if point is None or not math.isfinite(timestamp_s):
            self.rejected += 1
            return False
        held = self._positions.get(vehicle)
        if held is not None and timestamp_s < held[1]:
            return False
        self._positions[vehicle] = (point, timestamp_s)
        self.updates += 1
        return True

    def __call__(self, vehicle: str, now_s: float) -> Point | None:
        """The latest known position of ``vehicle`` (``now_s`` is not used)."""
        held = self._positions.get(vehicle)
        return None if held is None else held[0]

    def snapshot(self) -> dict[str, dict[str, object]]:
        """Vehicle -> ``{"position_m": [...], "timestamp_s": t}`` (stats replies)."""
        items = sorted(self._positions.items())
        return {v: {"position_m": list(p), "timestamp_s": None if math.isinf(t) else t}
                for v, (p, t) in items}
