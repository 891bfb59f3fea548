# Rule: simulated time only moves here, by popping the earliest event off a heap. No
# threads, no sleeps, no wall clock; ties run in the order they were scheduled, so a run
# is a pure function of its inputs and seed.
"""A virtual clock driven by an event heap (the simulated driver's scheduler)."""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from dataclasses import dataclass, field

from wm_client.clock import ManualClock


@dataclass(order=True, slots=True)
class _Event:
    t_s: float
    order: int
    fn: Callable[[], object] = field(compare=False)
    cancelled: bool = field(default=False, compare=False)


class EventHandle:
    """A scheduled call; :meth:`cancel` stops it from running."""

    __slots__ = ("_event",)

    def __init__(self, event: _Event) -> None:
        self._event = event

    @property
    def t_s(self) -> float:
        """When the call is due."""
        return self._event.t_s

    def cancel(self) -> None:
        """Do not run this call (no effect if it already ran)."""
        self._event.cancelled = True


class EventQueue:
    """Runs callables at virtual times; ``clock`` is the ManualClock it moves."""

    def __init__(self, clock: ManualClock | None = None) -> None:
        self.clock = clock if clock is not None else ManualClock()
        self._heap: list[_Event] = []
        self._order = 0
        self.events_run = 0

    @property
    def now_s(self) -> float:
        """Current virtual time."""
        return self.clock.now_s()

    def call_at(self, t_s: float, fn: Callable[[], object]) -> EventHandle:
        """Run ``fn()`` at virtual time ``t_s`` (not before now)."""
        if not math.isfinite(t_s):
            raise ValueError(f"event time must be finite, got {t_s!r}")
        if t_s < self.now_s:
            raise ValueError(f"cannot schedule at {t_s} s, before now ({self.now_s} s)")
        event = _Event(float(t_s), self._order, fn)
        self._order += 1
        heapq.heappush(self._heap, event)
        return EventHandle(event)

    def call_later(self, delay_s: float, fn: Callable[[], object]) -> EventHandle:
        """Run ``fn()`` ``delay_s`` seconds from now."""
        return self.call_at(self.now_s + delay_s, fn)

    def next_event_s(self) -> float | None:
        """Time of the earliest pending event, if any."""
        while self._heap and self._heap[0].cancelled:
            heapq.heappop(self._heap)
        return self._heap[0].t_s if self._heap else None

    def run_until(self, t_s: float) -> None:
        """Run every event due at or before ``t_s`` in time order, then set the clock to it."""
        if t_s < self.now_s:
            raise ValueError(f"cannot run back to {t_s} s from {self.now_s} s")
        heap = self._heap
        clock = self.clock
        while heap and heap[0].t_s <= t_s:
            event = heapq.heappop(heap)
            if event.cancelled:
                continue
            clock.set(event.t_s)
            self.events_run += 1
            event.fn()
        clock.set(t_s)

    def pending(self) -> int:
        """How many events are scheduled (cancelled ones may still be counted)."""
        return len(self._heap)
