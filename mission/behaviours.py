# Rule: a vehicle's behaviour is ``step(now_s, wm) -> next_wake_s`` and nothing else:
# it never knows which clock or transport is underneath, so the simulated driver and
# the live vehicle daemon run the same class. Knowledge goes only through ``wm``.
"""Simulated vehicles: the search vehicle (leader) and the inspection vehicles."""

from __future__ import annotations

import random
from collections.abc import Mapping, Sequence

from mission.kinematics import Kinematics, Point, distance_m
from mission.scenario import (
    INSPECTION_ROLE,
    SEARCH_ROLE,
    Scenario,
    TargetTruth,
    VehicleSpec,
)
from mission.search_sensor import build_sensor, lawnmower_waypoints
from planner.actions import GoTo, Idle, Inspect
from planner.allocator import Allocator
from planner.backpressure import LinkPressure
from planner.executor import InspectionExecutor
from planner.failover import LeadershipAllocator
from planner.knowledge import check_method
from planner.roles import interests_for_role
from wm_client.api import LinkBusy, WorldModel
from wm_client.model import EntityRef, NewValue

_ARRIVAL_EPS_S = 1e-9
MAX_DETECTIONS_PER_WRITE = 32
"""Detections written in one assert at most: a burst reaches a saturated link a batch at
a time, and the link's backpressure can stop it between batches."""
BUSY_RETRY_MAX_S = 30.0
"""The longest a busy link makes the detector wait before it tries its held detections."""


class VehicleBehaviour:
    """What every vehicle does: introduce itself, move, and report its position."""

    vehicle_type = "Vehicle"
    capabilities = ""
    interest_role = INSPECTION_ROLE

    def __init__(self, spec: VehicleSpec, scenario: Scenario, *, start_s: float = 0.0,
                 declare_interests: bool = True) -> None:
        self.spec = spec
        self.scenario = scenario
        self.kinematics = Kinematics(spec.start_m, spec.speed_mps, start_s)
        self.status = "idle"
        self._declare_interests = declare_interests
        self._started = False
        self._next_report_s = start_s

    @property
    def vehicle(self) -> str:
        """The vehicle id (``iauv1``)."""
        return self.spec.vehicle

    @property
    def distance_m(self) -> float:
        """Distance flown so far, integrated from the motion."""
        return self.kinematics.distance_m

    @property
    def position_m(self) -> Point:
        """Position at the last step."""
        return self.kinematics.position_m

    def step(self, now_s: float, wm: WorldModel) -> float:
        """Advance to ``now_s``, act through ``wm``; return when to be stepped next."""
        self.kinematics.advance(now_s)
        if not self._started:
            self._start(now_s, wm)
        wake_s = self._act(now_s, wm)
        if now_s >= self._next_report_s:
            self._report(now_s, wm)
            self._next_report_s = now_s + self.scenario.position_report_period_s
        arrival_s = self.kinematics.arrival_s()
        candidates = [wake_s, self._next_report_s]
        if arrival_s is not None:
            candidates.append(max(arrival_s, now_s + _ARRIVAL_EPS_S))
        return min(candidates)

    def _start(self, now_s: float, wm: WorldModel) -> None:
        self._started = True
        if self._declare_interests:
            wm.declare_interest(interests_for_role(self.interest_role))
        entity = self.spec.entity
        try:
            wm.assert_values([
                NewValue(entity, "type", self.vehicle_type, now_s),
                NewValue(entity, "capabilities", self.capabilities, now_s),
                NewValue(entity, "speed_mps", self.spec.speed_mps, now_s),
            ])
        except LinkBusy:  # a restart into a saturated link: introduce ourselves next step
            self._started = False

    def _report(self, now_s: float, wm: WorldModel) -> None:
        entity = self.spec.entity
        wm.assert_values([
            NewValue(entity, "position", self.kinematics.position_m, now_s),
            NewValue(entity, "distanceTravelled_m", self.kinematics.distance_m, now_s),
        ])

    def _set_status(self, now_s: float, wm: WorldModel, status: str) -> None:
        if status != self.status:
            self.status = status
            wm.assert_values([NewValue(self.spec.entity, "status", status, now_s)])

    def _act(self, now_s: float, wm: WorldModel) -> float:
        raise NotImplementedError


class SearchVehicle(VehicleBehaviour):
    """The leader: flies its lawnmower and writes each target its sensor detects.

    With the swath sensor (``detection = "geometric"``) a target is found when the
    vehicle passes abeam of it within half the swath (see ``mission.search_sensor``), so
    the vehicle is stepped at every such pass; with the paper's schedule it is stepped
    at each scheduled detection. It flies the pattern back and forth until its sensor has
    found every target of the ground truth (the simulator knows how many there are; a
    real survey would fly its planned pattern), then holds station.
    """

    vehicle_type = "SearchAUV"
    capabilities = "search allocation"
    interest_role = "leader"

    def __init__(self, spec: VehicleSpec, scenario: Scenario, targets: Sequence[TargetTruth],
                 *, seed: int = 0, start_s: float = 0.0, declare_interests: bool = True) -> None:
        super().__init__(spec, scenario, start_s=start_s, declare_interests=declare_interests)
        self.sensor = build_sensor(scenario, targets, seed)
        self.detections: list[tuple[float, str, Point]] = []
        """(time s, target, vehicle position) of every detection this vehicle reported."""
        self._waypoints = list(lawnmower_waypoints(scenario))
        self._next_waypoint: int | None = None
        self._held: list[tuple[float, TargetTruth]] = []
        self.pressure = LinkPressure(f"detector {spec.vehicle}")
        """When the link refused detections (held back and written later, in batches)."""
        self._last_fix: tuple[float, Point] | None = None

    def _act(self, now_s: float, wm: WorldModel) -> float:
        here = self.kinematics.position_m
        since_s, since_m = self._last_fix if self._last_fix is not None else (now_s, here)
        self._last_fix = (now_s, here)
        found = self.sensor.sweep(since_s, since_m, now_s, here)
        # a restarted live daemon does not report again what its world model holds
        found = [t for t in found if wm.latest(t.entity, "targetPosition") is None]
        for target in found:
            self._held.append((now_s, target))
            self.detections.append((now_s, target.entity, here))
        retry_s = self._report_detections(now_s, wm)
        if self.sensor.remaining == 0:
            self.kinematics.set_goal(None)
            self._set_status(now_s, wm, "done")
            return retry_s
        if not self.kinematics.moving:
            self.kinematics.set_goal(self._take_waypoint(here))
            self._set_status(now_s, wm, "searching")
        look_s = self.sensor.next_look_s(now_s, here, self.kinematics.goal_m,
                                         self.kinematics.speed_mps)
        return min(float("inf") if look_s is None else look_s, retry_s)

    def _report_detections(self, now_s: float, wm: WorldModel) -> float:
        """Write held detections (a batch at most), each stamped with its detection time;
        while the link answers busy, hold them and try again later. Returns when to."""
        if not self._held:
            return float("inf")
        batch = self._held[:MAX_DETECTIONS_PER_WRITE]
        detector = EntityRef(self.spec.entity)
        values: list[NewValue] = []
        for seen_s, target in batch:
            values += [
                NewValue(target.entity, "type", "Target", seen_s),
                NewValue(target.entity, "targetPosition", target.position_m, seen_s),
                NewValue(target.entity, "detectedBy", detector, seen_s),
            ]
        try:
            wm.assert_values(values)
        except LinkBusy as exc:
            self.pressure.busy(now_s, len(self._held), exc.retry_after_s)
            return now_s + min(max(exc.retry_after_s, 1.0), BUSY_RETRY_MAX_S)
        del self._held[:len(batch)]
        self.pressure.free(now_s, len(self._held))
        return now_s + 1.0 if self._held else float("inf")

    def _take_waypoint(self, here: Point) -> Point:
        """The next waypoint: the nearest one first (a restart resumes the pattern
        where the vehicle is), then in order, the pattern reversed at each end."""
        if self._next_waypoint is None:
            self._next_waypoint = min(range(len(self._waypoints)),
                                      key=lambda i: distance_m(self._waypoints[i], here))
        point = self._waypoints[self._next_waypoint]
        self._next_waypoint += 1
        if self._next_waypoint == len(self._waypoints):
            self._waypoints.reverse()
            self._next_waypoint = 1
        return point


class InspectionVehicle(VehicleBehaviour):
    """An inspection vehicle: asks its executor what to do, flies there, inspects, classifies.

    The executor is asked every ``executor_check_period_s``, on arrival and when an
    inspection ends; an inspection lasts ``inspection_duration_s`` and is not
    interrupted. The classification written is the target's true class.
    """

    vehicle_type = "InspectionAUV"
    capabilities = "inspection classification allocation"
    interest_role = INSPECTION_ROLE

    def __init__(self, spec: VehicleSpec, scenario: Scenario, truth: Mapping[str, str],
                 executor: InspectionExecutor, *, start_s: float = 0.0,
                 declare_interests: bool = True) -> None:
        super().__init__(spec, scenario, start_s=start_s, declare_interests=declare_interests)
        self.truth = dict(truth)
        self.executor = executor
        self.inspected: list[str] = []
        self._inspecting: str | None = None
        self._inspect_end_s = 0.0
        self._heading_to: str | None = None
        self._next_decide_s = start_s

    def _act(self, now_s: float, wm: WorldModel) -> float:
        decide_now = False
        if self._inspecting is not None:
            if now_s + _ARRIVAL_EPS_S < self._inspect_end_s:
                return self._inspect_end_s
            target = self._inspecting
            self._inspecting = None
            self.executor.complete_inspection(now_s, wm, target, self._true_class(target))
            self.inspected.append(target)
            decide_now = True
        if self._heading_to is not None and not self.kinematics.moving:
            decide_now = True
        if decide_now or now_s >= self._next_decide_s:
            self._apply(now_s, wm, self.executor.decide(now_s, wm, self.kinematics.position_m))
            self._next_decide_s = now_s + self.scenario.executor_check_period_s
        if self._inspecting is not None:
            return self._inspect_end_s
        return self._next_decide_s

    def _apply(self, now_s: float, wm: WorldModel, action: GoTo | Inspect | Idle) -> None:
        if isinstance(action, GoTo):
            self.kinematics.set_goal(tuple(action.position))  # type: ignore[arg-type]
            self._heading_to = action.target
            self._set_status(now_s, wm, "transit")
        elif isinstance(action, Inspect):
            self.kinematics.set_goal(None)
            self._heading_to = None
            self._inspecting = action.target
            self._inspect_end_s = now_s + self.scenario.inspection_duration_s
            self._set_status(now_s, wm, "inspecting")
        else:
            self.kinematics.set_goal(None)
            self._heading_to = None
            self._set_status(now_s, wm, "idle")

    def _true_class(self, target: str) -> str:
        try:
            return self.truth[target]
        except KeyError:
            raise KeyError(f"{self.vehicle} inspected {target!r}, which is not in the "
                           "scenario's ground truth") from None


def build_vehicle(scenario: Scenario, spec: VehicleSpec, targets: Sequence[TargetTruth], *,
                  method: str, seed: int, start_s: float = 0.0,
                  declare_interests: bool = True) -> VehicleBehaviour:
    """The behaviour of ``spec`` for this scenario, ground truth, method and seed."""
    if spec.role == SEARCH_ROLE:
        return SearchVehicle(spec, scenario, targets, seed=seed, start_s=start_s,
                             declare_interests=declare_interests)
    if spec.role == INSPECTION_ROLE:
        rng = random.Random(f"executor:{seed}:{spec.vehicle}")
        executor = InspectionExecutor(spec.vehicle, check_method(method), rng,
                                      arrival_tolerance_m=scenario.arrival_tolerance_m,
                                      default_leader=scenario.leader,
                                      guard_s=scenario.executor_check_period_s,
                                      inspection_s=scenario.inspection_duration_s,
                                      takeover_after_s=scenario.takeover_after_s)
        truth = {t.entity: t.true_class for t in targets}
        return InspectionVehicle(spec, scenario, truth, executor, start_s=start_s,
                                 declare_interests=declare_interests)
    raise ValueError(f"unknown role {spec.role!r} for vehicle {spec.vehicle}")


def build_allocator(scenario: Scenario, seed: int, *, vehicle: str | None = None,
                    replan_period_s: float | None = None) -> LeadershipAllocator:
    """The allocator of ``vehicle`` (default: the scenario's leader) for this scenario and
    seed, the same in both drivers: it allocates while ``vehicle`` leads, else stands by.
    ValueError for the auction method, which has no allocator.

    It gives up on a suspected vehicle after an executor check period beyond its
    threshold (the vehicle notices it lost the leader first), and checks liveness and
    leadership every executor check period.
    """
    if scenario.method == "auction":
        raise ValueError("the auction method has no allocator: inspection vehicles bid")
    me = scenario.leader if vehicle is None else vehicle
    period_s = scenario.replan_period_s if replan_period_s is None else replan_period_s
    seed_text = f"allocator:{seed}" if me == scenario.leader else f"allocator:{seed}:{me}"
    allocator = Allocator(me, check_method(scenario.method), random.Random(seed_text),
                          replan_period_s=period_s, service_m=scenario.inspection_service_m,
                          guard_s=scenario.executor_check_period_s,
                          liveness_check_s=scenario.executor_check_period_s,
                          inspection_s=scenario.inspection_duration_s,
                          takeover_after_s=scenario.takeover_after_s)
    return LeadershipAllocator(me, allocator, default_leader=scenario.leader,
                               check_period_s=scenario.executor_check_period_s)
