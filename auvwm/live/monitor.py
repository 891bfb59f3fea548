# Rule: the live mission monitor only watches: it reads each vehicle's own server (change
# notifications, plus a periodic poll that covers restarts and missed notifications) and
# decides completion with the simulator's MissionObserver. It never writes knowledge.
"""Watch a live team's servers until the paper's completion condition holds."""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable, Mapping
from typing import Any

from mission.inspections import inspection_report, leader_changes
from mission.observer import MissionObserver
from mission.scenario import INSPECTION_ROLE, SEARCH_ROLE, Scenario, TargetTruth
from wm_client.api import WorldModel, WorldModelError
from wm_client.clock import MissionClock
from wm_client.model import EntityRef, PropertyValue
from wm_server.json_log import EventLog

Connect = Callable[[str], WorldModel]


class MissionMonitor:
    """Observes every island; ``run()`` returns the mission summary (completed or not)."""

    def __init__(
        self,
        scenario: Scenario,
        truth: tuple[TargetTruth, ...],
        islands: Mapping[str, str],
        connect: Connect,
        clock: MissionClock,
        stop: threading.Event,
        log: EventLog,
        *,
        timeout_s: float,
        poll_s: float = 1.0,
        failures: Mapping[str, float] | None = None,
    ) -> None:
        team = [s.vehicle for s in scenario.vehicles()]
        if sorted(islands) != sorted(team):
            raise ValueError(f"--island vehicles {sorted(islands)} do not match the "
                             f"scenario's team {sorted(team)}")
        self.scenario = scenario
        self.truth = truth
        self.islands = dict(islands)
        self.clock = clock
        self.stop = stop
        self.log = log
        self.timeout_s = timeout_s
        self.poll_s = poll_s
        self.observer = MissionObserver(
            team, [t.entity for t in truth],
            search_vehicles=[s.vehicle for s in scenario.vehicles() if s.role == SEARCH_ROLE])
        self.failures = dict(failures or {})
        unknown = sorted(set(self.failures) - set(team))
        if unknown:
            raise ValueError(f"--fail names vehicles outside the team: {unknown}")
        self._connect = connect
        self._clients: dict[str, WorldModel] = {}
        self._streams: dict[str, Any] = {}
        self._arrivals: queue.Queue[tuple[str, float, PropertyValue]] = queue.Queue()
        self.reconnects = 0

    # ------------------------------------------------------------------ connections
    def _client(self, vehicle: str) -> WorldModel | None:
        client = self._clients.get(vehicle)
        if client is not None:
            return client
        try:
            client = self._connect(vehicle)
            subscribe = getattr(client, "subscribe", None)
            if callable(subscribe):
                self._streams[vehicle] = subscribe(
                    self._on_change(vehicle), cls="Target", prop="classification")
        except WorldModelError as exc:
            self.log("server_unavailable", "warning", island=vehicle, error=str(exc))
            self._drop(vehicle, client)
            return None
        self._clients[vehicle] = client
        self.log("watching", island=vehicle, endpoint=self.islands[vehicle])
        return client

    def _drop(self, vehicle: str, client: WorldModel | None) -> None:
        stream = self._streams.pop(vehicle, None)
        if stream is not None:
            stream.cancel()
        self._clients.pop(vehicle, None)
        closer = getattr(client, "close", None)
        if callable(closer):
            closer()

    def _on_change(self, vehicle: str) -> Callable[[PropertyValue], None]:
        def on_change(pv: PropertyValue) -> None:  # runs on the stream's thread
            self._arrivals.put((vehicle, self.clock.now_s(), pv))

        return on_change

    def close(self) -> None:
        """Close every client."""
        for vehicle, client in list(self._clients.items()):
            self._drop(vehicle, client)

    # ------------------------------------------------------------------ watching
    def _poll(self, vehicle: str) -> None:
        client = self._client(vehicle)
        if client is None:
            return
        try:
            states = client.entities("Target")
        except WorldModelError as exc:
            self.log("server_lost", "warning", island=vehicle, error=str(exc))
            self.reconnects += 1
            self._drop(vehicle, client)
            return
        now_s = self.clock.now_s()
        # positions too: once the search vehicle is lost, the known targets count
        found = [s.latest[p] for s in states for p in ("targetPosition", "classification")
                 if p in s.latest]
        self.observer.observe(vehicle, now_s, found)

    def _drain(self) -> None:
        while True:
            try:
                vehicle, now_s, pv = self._arrivals.get_nowait()
            except queue.Empty:
                return
            self.observer.observe(vehicle, now_s, (pv,))

    def run(self) -> dict[str, Any]:
        """Watch until complete, timed out (mission time) or stopped; return the summary."""
        reported = -1
        while not self.stop.is_set():
            now_s = self.clock.now_s()
            for vehicle, at_s in self.failures.items():
                if now_s >= at_s and vehicle not in self.observer.failed:
                    # what the survivors hold now, not at the last poll: the completion
                    # check that the loss triggers counts the targets they know of
                    for other in self.islands:
                        if other != vehicle and other not in self.observer.failed:
                            self._poll(other)
                    self._drain()
                    self.observer.vehicle_failed(vehicle, at_s)
                    self.log("vehicle_lost", vehicle=vehicle, at_s=at_s)
            for vehicle in self.islands:
                if vehicle not in self.observer.failed:
                    self._poll(vehicle)
            self._drain()
            counts = self.observer.classified_counts()
            if sum(counts.values()) != reported:
                reported = sum(counts.values())
                self.log("progress", now_s=round(self.clock.now_s(), 3), classified=counts)
            if self.observer.complete or self.clock.now_s() > self.timeout_s:
                break
            self.stop.wait(self.poll_s)
        self._drain()
        return self.summary()

    # ------------------------------------------------------------------ results
    def _latest(self, vehicle: str, entity: str, prop: str) -> PropertyValue | None:
        client = self._client(vehicle)
        if client is None:
            return None
        try:
            return client.latest(entity, prop)
        except WorldModelError:
            return None

    def _assignments(self, task: str) -> list[tuple[float, str]]:
        """Every assignee the leader's store holds for ``task``: (mission time, vehicle)."""
        client = self._client(self.scenario.leader)
        if client is None:
            return []
        try:
            values = client.history(task, "assignee")
        except WorldModelError:
            return []
        return [(round(pv.timestamp_s, 3), pv.value.id.split("/", 1)[1]) for pv in values
                if isinstance(pv.value, EntityRef)]

    def summary(self) -> dict[str, Any]:
        """What the monitor saw, in the simulator's summary vocabulary where it can."""
        specs = self.scenario.vehicles()
        inspection = [s.vehicle for s in specs if s.role == INSPECTION_ROLE]
        distances: dict[str, float | None] = {}
        for spec in specs:
            pv = self._latest(spec.vehicle, spec.entity, "distanceTravelled_m")
            distances[spec.vehicle] = round(float(pv.value), 3) if pv is not None \
                and isinstance(pv.value, int | float) else None
        inspected: dict[str, list[str]] = {}
        for vehicle in inspection:
            mine = []
            for target in self.truth:
                pv = self._latest(vehicle, target.entity, "classifiedBy")
                if pv is not None and isinstance(pv.value, EntityRef) \
                        and pv.value.id == f"vehicle/{vehicle}":
                    mine.append(target.entity)
            inspected[vehicle] = mine
        assignees: dict[str, str] = {}
        history: dict[str, list[tuple[float, str]]] = {}
        for target in self.truth:
            task = "task/" + target.entity.split("/", 1)[1]
            pv = self._latest(self.scenario.leader, task, "assignee")
            if pv is not None and isinstance(pv.value, EntityRef):
                assignees[target.entity] = pv.value.id.split("/", 1)[1]
            history[task] = self._assignments(task)
        known = [d for v, d in distances.items() if v in inspection and d is not None]
        resilience = self._resilience()
        completed_at = self.observer.completed_at_s
        return {
            "method": self.scenario.method,
            "targets": self.scenario.targets,
            "completed": self.observer.complete,
            "completion_time_s": None if completed_at is None else round(completed_at, 3),
            "ended_at_s": round(self.clock.now_s(), 3),
            "total_distance_m": round(sum(known), 3) if len(known) == len(inspection) else None,
            "search_distance_m": distances.get(self.scenario.leader),
            "distance_per_vehicle_m": distances,
            "inspected_by_vehicle": inspected,
            "assignees": assignees,
            "assignment_history": history,
            "classified_counts": self.observer.classified_counts(),
            "knowledge_latency_s": self.observer.knowledge_latency_summary(),
            "monitor_reconnects": self.reconnects,
            **resilience,
        }

    def _history(self, vehicle: str, entity: str, prop: str) -> list[PropertyValue]:
        client = self._client(vehicle)
        if client is None:
            return []
        try:
            return client.history(entity, prop)
        except WorldModelError:
            return []

    def _resilience(self) -> dict[str, Any]:
        """Leader changes and duplicate/stale inspections, from the surviving servers
        (the same rules as the simulator's summary)."""
        survivors = [v for v in self.islands if v not in self.observer.failed]
        values: list[PropertyValue] = []
        for vehicle in survivors:
            values += self._history(vehicle, "mission/main", "term")
            for target in self.truth:
                task = "task/" + target.entity.split("/", 1)[1]
                values += self._history(vehicle, target.entity, "classification")
                values += self._history(vehicle, task, "assignee")
                values += self._history(vehicle, task, "inProgressBy")
        report = inspection_report(values, self.scenario.leader)
        return {
            "failures": [{"vehicle": v, "t_s": t} for v, t in sorted(self.failures.items())],
            "leader_changes": leader_changes(values),
            "final_leader": report["final_leader"],
            "duplicate_inspections": report["duplicate_inspections"],
            "stale_inspections": report["stale_inspections"],
            "classified_by": report["classified_by"],
            "targets_counted": len(self.observer.counted_targets()),
        }
