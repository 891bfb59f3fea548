# Rule: what the simulator reports about faults and their handling, read off a finished
# mission (the observer's receipts, the services' liveness views, the allocators'
# counters) and nothing else.
"""The fault part of a simulated mission's summary."""

from __future__ import annotations

from typing import Any

from mission.inspections import inspection_report, leader_changes


def _r(x: float) -> float:
    return round(x, 3)


def resilience_summary(mission: Any) -> dict[str, Any]:
    """Faults, leadership changes, failovers, reassignments, inspections and suspicions of
    a finished ``mission.sim_driver.MissionRun``."""
    values = [r.value for r in mission.observer.receipts]
    survived = {r.value.fact_id for r in mission.observer.receipts
                if r.value.prop == "classification" and r.vehicle not in mission.dead}
    lost = {pv.fact_id for pv in values if pv.prop == "classification"} - survived
    report = inspection_report(values, mission.scenario.leader, lost)
    changes = leader_changes(values)
    failovers = []
    previous = mission.scenario.leader
    for change in changes:
        plans = [r.value.timestamp_s for r in mission.observer.receipts
                 if r.value.prop == "assignee" and r.value.source == change["vehicle"]
                 and r.value.timestamp_s >= change["t"]]
        heard_s = mission._last_heard_s.get(previous)
        failovers.append({**change, "previous_leader": previous,
                          "previous_last_heard_s": None if heard_s is None else _r(heard_s),
                          "first_plan_s": _r(min(plans)) if plans else None})
        previous = change["vehicle"]
    suspicions = sum(view.suspicions for v in mission.team.vehicles if v not in mission.dead
                     for view in mission.team.service(v).liveness())
    detection: list[float] = []
    for failure in mission.faults.failures:
        for vehicle in mission.team.vehicles:
            if vehicle in mission.dead:
                continue
            for view in mission.team.service(vehicle).liveness():
                if view.peer == failure.vehicle and view.last_heard_s is not None:
                    detection.append(view.last_heard_s + view.suspect_after_s - failure.at_s)
    counted = mission.observer.counted_targets()
    return {
        **mission.faults.as_dict(),
        "leader_changes": changes,
        "failovers": failovers,
        "final_leader": report["final_leader"],
        "duplicate_inspections": report["duplicate_inspections"],
        "stale_inspections": report["stale_inspections"],
        "reassigned_tasks": sum(a.allocator.reassigned for a in mission.allocators.values()),
        # decisions an inspection vehicle spent at a target waiting for the team's votes
        "vote_waits": {v: behaviour.executor.vote_waits
                       for v, behaviour in mission.vehicles.items()
                       if getattr(behaviour, "executor", None) is not None},
        # ... and catching up after it regained contact (planner.executor, decide)
        "catch_up_waits": {v: behaviour.executor.catch_up_waits
                           for v, behaviour in mission.vehicles.items()
                           if getattr(behaviour, "executor", None) is not None},
        "targets_counted": len(counted),
        "suspicions": suspicions,
        "suspected_after_failure_s": [_r(x) for x in detection],
    }
