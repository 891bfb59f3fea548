# Rule: the virtual clock runs events in time order, ties in scheduling order.
"""Tests of EventQueue."""

from __future__ import annotations

import pytest

from channel_sim.event_queue import EventQueue


def test_events_run_in_time_then_schedule_order() -> None:
    q = EventQueue()
    seen: list[tuple[float, str]] = []
    q.call_at(5.0, lambda: seen.append((q.now_s, "b")))
    q.call_at(1.0, lambda: seen.append((q.now_s, "a")))
    q.call_at(5.0, lambda: seen.append((q.now_s, "c")))
    q.run_until(4.0)
    assert seen == [(1.0, "a")]
    assert q.now_s == 4.0
    q.run_until(10.0)
    assert seen == [(1.0, "a"), (5.0, "b"), (5.0, "c")]
    assert q.now_s == 10.0


def test_events_may_schedule_more_events_and_cancel() -> None:
    q = EventQueue()
    ticks: list[float] = []

    def tick() -> None:
        ticks.append(q.now_s)
        q.call_later(2.0, tick)

    q.call_at(0.0, tick)
    h = q.call_at(3.0, lambda: ticks.append(-1.0))
    h.cancel()
    q.run_until(7.0)
    assert ticks == [0.0, 2.0, 4.0, 6.0]
    assert q.next_event_s() == 8.0


def test_cannot_schedule_in_the_past_or_run_backwards() -> None:
    q = EventQueue()
    q.run_until(5.0)
    with pytest.raises(ValueError):
        q.call_at(4.0, lambda: None)
    with pytest.raises(ValueError):
        q.call_at(float("nan"), lambda: None)
    with pytest.raises(ValueError):
        q.run_until(1.0)
