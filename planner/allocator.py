# Rule: the leader's allocation behaviour, written only against the WorldModel interface.
# ``step(now_s, wm)`` reads tasks, targets and vehicle positions from the leader's own
# world model, writes tasks and assignments back to it (only what changed: every write
# costs link bandwidth), and returns when it next wants to run. Pure: no I/O, no clock.
"""The centralised allocator run by the leader (paper IV and V)."""

from __future__ import annotations

import math
import random
from collections.abc import Mapping

from planner.backpressure import LinkPressure
from planner.clustering import efficient_allocation
from planner.greedy import VehiclePlan, choose_vehicle
from planner.improved import DEFAULT_MAKESPAN_WEIGHT, improved_allocation
from planner.knowledge import (
    Method,
    TargetView,
    TaskView,
    check_method,
    inspection_team,
    read_targets,
    read_tasks,
    read_vehicles,
    task_for_target,
    vehicle_entity,
)
from planner.leadership import given_up_peers, released_peers
from wm_client.api import LinkBusy, RequestTimeout, ServerUnreachable, WorldModel
from wm_client.model import EntityRef, NewValue

OPEN, ASSIGNED, DONE = "open", "assigned", "done"
RETRY_S = 10.0
"""When the world-model server did not answer, the next step is wanted this much later."""
MAX_NEW_TASKS = 64
"""Tasks created per round at most: a burst of detections becomes tasks a batch at a time,
so a saturated link is not handed thousands of values at once."""


class Allocator:
    """Creates an InspectionTask per target and assigns tasks to inspection vehicles.

    * every step: a task for each known target that has none (``taskState`` open);
    * ``efficient``: every ``replan_period_s``, k-means++ clusters of the remaining
      unclassified targets (one per inspection vehicle), matched to vehicles by
      minimum total vehicle-to-centre distance; only changed assignees are written;
    * ``greedy``: each unassigned task goes, once, to the vehicle whose
      nearest-neighbour tour grows least;
    * ``improved``: like efficient, but the clusters seed a cross-vehicle local search
      (see ``planner.improved``) that accounts for each vehicle's position.

    ``makespan_weight`` and ``service_m`` (an inspection's duration times the vehicles'
    speed, in metres) tune the improved objective and are ignored by the other methods.

    The sub-team is every Vehicle whose ``capabilities`` include ``inspection`` and whose
    position the leader knows (possibly stale), less the vehicles the leader has given up
    on: suspected (``WorldModel.liveness``) for ``guard_s`` beyond their threshold. Their
    open tasks go to the others (counted in ``reassigned``); a vehicle heard again
    rejoins. A task marked in progress (``inProgressBy``) by a vehicle of the sub-team
    stays with it; one marked by a given-up vehicle is reassigned only once that vehicle
    is released (given up for ``inspection_s`` longer: an inspection it had under way
    would be over; and silent for ``takeover_after_s``, the time a cut-off vehicle is
    given to come back with its result) and nothing else is left (the vehicle may be
    cut off, not dead, and finish it). A change of the sub-team re-plans at once
    (efficient, improved); with ``liveness_check_s`` the allocator also wakes that often
    to notice one.
    """

    def __init__(self, leader_vehicle: str, method: Method, rng: random.Random, *,
                 replan_period_s: float, makespan_weight: float = DEFAULT_MAKESPAN_WEIGHT,
                 service_m: float = 0.0, guard_s: float = 0.0,
                 liveness_check_s: float | None = None, inspection_s: float = 0.0,
                 takeover_after_s: float = 0.0) -> None:
        self.leader = vehicle_entity(leader_vehicle)
        self.method: Method = check_method(method)
        if self.method == "auction":
            raise ValueError("the auction method has no allocator: inspection vehicles bid")
        if not math.isfinite(replan_period_s) or replan_period_s <= 0:
            raise ValueError(f"replan_period_s must be a positive number, got {replan_period_s}")
        self.replan_period_s = float(replan_period_s)
        if makespan_weight < 0 or service_m < 0:
            raise ValueError("makespan_weight and service_m must be >= 0")
        self.makespan_weight = float(makespan_weight)
        self.service_m = float(service_m)
        if not math.isfinite(guard_s) or guard_s < 0:
            raise ValueError(f"guard_s must be >= 0, got {guard_s}")
        if liveness_check_s is not None and not (math.isfinite(liveness_check_s)
                                                 and liveness_check_s > 0):
            raise ValueError(f"liveness_check_s must be > 0, got {liveness_check_s}")
        if not math.isfinite(inspection_s) or inspection_s < 0:
            raise ValueError(f"inspection_s must be >= 0, got {inspection_s}")
        if not math.isfinite(takeover_after_s) or takeover_after_s < 0:
            raise ValueError(f"takeover_after_s must be >= 0, got {takeover_after_s}")
        self.takeover_after_s = float(takeover_after_s)
        self.guard_s = float(guard_s)
        self.inspection_s = float(inspection_s)
        self.liveness_check_s = liveness_check_s
        self._released: frozenset[str] = frozenset()
        self.terms: dict[str, int] | None = None
        """Writer -> leadership term (set by a LeadershipAllocator; None: one leader)."""
        self._rng = rng
        self._next_replan_s = -math.inf
        self._planned: set[str] = set()  # the remaining targets at the last re-plan
        self._team_members: frozenset[str] | None = None
        self.reassigned = 0
        self.tasks_created = 0
        self.assignments_written = 0
        self.plans_restated = 0
        """Assignments written again because a lower term's later value hid them."""
        self.replans = 0
        self.errors = 0
        self.pressure = LinkPressure("allocator")
        """When the link refused new tasks (they are created at a later round)."""
        self._retry_s = math.inf

    def step(self, now_s: float, wm: WorldModel) -> float:
        """Run one allocation round at ``now_s``; return the time it next wants to run.

        The caller may also call it earlier (e.g. right after a detection): tasks are
        created and greedy assignments made on every call, efficient re-planning only
        when its period is due. If the server does not answer (``ServerUnreachable``,
        ``RequestTimeout``) the round is abandoned, counted in ``errors``, and retried
        ``RETRY_S`` later; a rejected request (``RequestRejected``, our bug) is raised.
        While the link is busy (``LinkBusy``) new tasks wait for a later round (noted in
        ``pressure``); assignments, latest-only values, are always written.
        """
        self._retry_s = math.inf
        try:
            next_s = self._step(now_s, wm)
        except (ServerUnreachable, RequestTimeout):
            self.errors += 1
            return now_s + min(RETRY_S, self.replan_period_s)
        return min(next_s, self._retry_s)

    def _step(self, now_s: float, wm: WorldModel) -> float:
        targets = read_targets(wm)
        tasks = read_tasks(wm, self.terms)
        self._create_tasks(now_s, wm, targets, tasks)
        self._restate_hidden_plans(now_s, wm, targets, tasks)
        views = wm.liveness()
        given_up = given_up_peers(views, self.guard_s)
        self._released = frozenset(
            "vehicle/" + v for v in released_peers(views, self.guard_s, self.inspection_s,
                                               self.takeover_after_s))
        team = {v: p for v, p in inspection_team(read_vehicles(wm)).items()
                if v.split("/", 1)[1] not in given_up}
        members = frozenset(team)
        changed = self._team_members is not None and members != self._team_members
        self._team_members = members
        wake_s = math.inf if self.liveness_check_s is None else now_s + self.liveness_check_s
        if self.method == "greedy":
            self._assign_greedy(now_s, wm, targets, tasks, team)
            return min(now_s + self.replan_period_s, wake_s)
        changed = changed or (self.method == "improved"
                              and set(_remaining(targets, tasks)) != self._planned)
        if now_s >= self._next_replan_s or changed:
            if not self._replan(now_s, wm, targets, tasks, team):
                # the period runs from the last plan made: a round with no target or no
                # team (e.g. the team's positions arriving before the first detection)
                # plans nothing, so it must not shift every later re-plan; a new target
                # wakes the allocator (both drivers), so this is only a fallback
                return min(now_s + self.replan_period_s, wake_s)
            self._next_replan_s = now_s + self.replan_period_s
        return min(self._next_replan_s, wake_s)

    # ------------------------------------------------------------------ tasks
    def _create_tasks(self, now_s: float, wm: WorldModel, targets: Mapping[str, TargetView],
                      tasks: dict[str, TaskView]) -> None:
        values: list[NewValue] = []
        new: list[TaskView] = []
        waiting = 0
        for target in sorted(targets, key=lambda t: (targets[t].detected_s, t)):
            task = task_for_target(target)
            if task in tasks:
                continue
            if len(new) == MAX_NEW_TASKS:
                waiting += 1
                continue
            values += [NewValue(task, "type", "InspectionTask", now_s),
                       NewValue(task, "target", EntityRef(target), now_s),
                       NewValue(task, "taskState", OPEN, now_s)]
            new.append(TaskView(task, target, None, OPEN))
        if not values:
            return
        try:
            wm.assert_values(values)
        except LinkBusy as exc:
            self.pressure.busy(now_s, len(new) + waiting, exc.retry_after_s)
            self._retry_s = now_s + min(max(exc.retry_after_s, 1.0), RETRY_S)
            return
        self.pressure.free(now_s, waiting)
        for view in new:
            tasks[view.entity] = view
        self.tasks_created += len(new)
        if waiting:
            self._retry_s = now_s + 1.0

    # ------------------------------------------------------------------ efficient
    def _replan(self, now_s: float, wm: WorldModel, targets: Mapping[str, TargetView],
                tasks: Mapping[str, TaskView], team: Mapping[str, tuple[float, ...]]) -> bool:
        """Re-plan the remaining targets; False if there was nothing to plan (no target
        left or no team)."""
        self._planned = set(_remaining(targets, tasks))
        free, pinned = _split(targets, tasks, team, self._released)
        if not (free or pinned) or not team:
            return False
        self.replans += 1
        points = {t: targets[t].position for t in free}
        if not points:
            self._write_assignments(now_s, wm, tasks, pinned, team)
            return True
        if self.method == "efficient":
            allocation = efficient_allocation(team, points, self._rng)
        else:
            commitments = {v: [t for t in free if tasks[task_for_target(t)].assignee == v]
                           for v in team}
            allocation = improved_allocation(team, points, self._rng, commitments=commitments,
                                             makespan_weight=self.makespan_weight,
                                             service_m=self.service_m)
        self._write_assignments(now_s, wm, tasks, {**allocation, **pinned}, team)
        return True

    # ------------------------------------------------------------------ greedy
    def _assign_greedy(self, now_s: float, wm: WorldModel, targets: Mapping[str, TargetView],
                       tasks: Mapping[str, TaskView],
                       team: Mapping[str, tuple[float, ...]]) -> None:
        if not team:
            return
        free, pinned = _split(targets, tasks, team, self._released)
        unassigned = [t for t in free if tasks[task_for_target(t)].assignee not in team]
        owned: dict[str, list[str]] = {v: [] for v in team}
        for target in [*free, *pinned]:
            assignee = pinned.get(target) or tasks[task_for_target(target)].assignee
            if assignee in owned:
                owned[assignee].append(target)
        allocation: dict[str, str] = dict(pinned)
        for target in sorted(unassigned, key=lambda t: (targets[t].detected_s, t)):
            plans = {v: VehiclePlan(team[v], tuple(targets[t].position for t in owned[v]))
                     for v in team}
            chosen = choose_vehicle(plans, targets[target].position)
            owned[chosen].append(target)
            allocation[target] = chosen
        self._write_assignments(now_s, wm, tasks, allocation, team)

    # ------------------------------------------------------------------ writes
    def _restate_hidden_plans(self, now_s: float, wm: WorldModel,
                              targets: Mapping[str, TargetView],
                              tasks: Mapping[str, TaskView]) -> None:
        """Write again, under this leader's term and at ``now_s``, every open task's
        assignment whose deciding plan value (highest writer term) is not also the task's
        newest ``assignee`` value by time. After a split (two leaders, one cut off) a
        lower-term leader's later-stamped value hides the higher term's plan from the
        link, which carries an assignment as latest-only state (its newest value): the
        vehicles that hold only the hidden-by value would vote for it for good, and the
        assignee would wait for their votes."""
        if self.terms is None or len(self.terms) <= 1:
            return
        values: list[NewValue] = []
        for task in tasks.values():
            if task.plan is None or task.assignee is None or task.state == DONE:
                continue
            target = targets.get(task.target) if task.target is not None else None
            if target is not None and target.classification is not None:
                continue
            newest = wm.latest(task.entity, "assignee")
            if newest is not None and newest.fact_id != task.plan.fact_id:
                values.append(NewValue(task.entity, "assignee", EntityRef(task.assignee),
                                       now_s))
        if values:
            wm.assert_values(values)
            self.plans_restated += len(values)

    def _write_assignments(self, now_s: float, wm: WorldModel, tasks: Mapping[str, TaskView],
                           allocation: Mapping[str, str], team: Mapping[str, object]) -> None:
        values: list[NewValue] = []
        for target in sorted(allocation):
            task = tasks[task_for_target(target)]
            vehicle = allocation[target]
            if task.assignee == vehicle:
                continue
            if task.assignee is not None and task.assignee not in team:
                self.reassigned += 1
            values.append(NewValue(task.entity, "assignee", EntityRef(vehicle), now_s))
            if task.state != ASSIGNED:
                values.append(NewValue(task.entity, "taskState", ASSIGNED, now_s))
            self.assignments_written += 1
        if values:
            wm.assert_values(values)


def _remaining(targets: Mapping[str, TargetView], tasks: Mapping[str, TaskView]) -> list[str]:
    """Targets still to be classified (no classification, task not done), sorted."""
    out = []
    for target, view in targets.items():
        task = tasks.get(task_for_target(target))
        if view.classification is None and task is not None and task.state != DONE:
            out.append(target)
    return sorted(out)


def _split(targets: Mapping[str, TargetView], tasks: Mapping[str, TaskView],
           team: Mapping[str, object], released: frozenset[str]
           ) -> tuple[list[str], dict[str, str]]:
    """The remaining targets free to (re)plan, and those pinned to the team member that
    marked them in progress. Targets in progress by a vehicle outside the team are free
    only once it is ``released`` and nothing else is left."""
    free: list[str] = []
    pinned: dict[str, str] = {}
    orphaned: list[str] = []
    for target in _remaining(targets, tasks):
        inspector = tasks[task_for_target(target)].in_progress_by
        if inspector is None:
            free.append(target)
        elif inspector in team:
            pinned[target] = inspector
        elif inspector in released:
            orphaned.append(target)
    if not free and not pinned:
        free = orphaned
    return free, pinned
