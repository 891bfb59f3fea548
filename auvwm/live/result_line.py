# Rule: the one line a person reads when a live team's mission ends, built from the
# monitor's result alone (the JSON log line beside it keeps every figure). Pure.
"""result_line: a readable closing line for `auvwm team up`."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


def result_line(result: Mapping[str, Any], exit_code: int) -> str:
    """``team up: mission completed at 2086 s mission time (34.8 min), ...`` from the
    monitor's result (missing fields are left out, never guessed)."""
    done = result.get("completion_time_s")
    if result.get("completed") and isinstance(done, int | float):
        head = f"mission completed at {done:.0f} s mission time ({done / 60:.1f} min)"
    else:
        ended = result.get("ended_at_s")
        when = f" (ended at {ended:.0f} s mission time)" if isinstance(ended, int | float) \
            else ""
        head = f"mission NOT completed{when}"
    parts = [head]
    targets, counted = result.get("targets"), result.get("targets_counted")
    if isinstance(targets, int):
        # after the search vehicle's loss only the targets found by then count
        fewer = isinstance(counted, int) and counted != targets
        parts.append(f"{targets} targets" + (f" ({counted} counted for completion)"
                                             if fewer else ""))
    changes = result.get("leader_changes")
    if isinstance(changes, list) and changes and isinstance(changes[-1], Mapping):
        last = changes[-1]
        if isinstance(last.get("t"), int | float):
            parts.append(f"leader {last.get('vehicle')} from {last['t']:.0f} s (term "
                         f"{last.get('term')})")
    counts = result.get("classified_counts")
    if isinstance(counts, Mapping) and counts:
        parts.append("classified at " + ", ".join(f"{v} {n}" for v, n in sorted(counts.items())))
    duplicates = result.get("duplicate_inspections")
    if isinstance(duplicates, int):
        parts.append(f"{duplicates} duplicate inspection{'' if duplicates == 1 else 's'}")
    distance = result.get("total_distance_m")
    if isinstance(distance, int | float):
        parts.append(f"inspection vehicles travelled {distance:.0f} m")
    return "team up: " + "; ".join(parts) + f"; exit code {exit_code}"
