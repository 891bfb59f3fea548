# Rule: an inspection vehicle's task execution, written only against the WorldModel
# interface. ``decide`` reads the vehicle's own world model (the assignments reach it
# through the sync core) and returns an Action; ``complete_inspection`` writes the
# result back. Pure: no I/O, no clock, the random generator is handed in.
"""The inspection executor (paper V.A, last paragraphs, and V.B, last paragraph)."""

from __future__ import annotations

import math
import random
from collections.abc import Mapping, Sequence

from planner.actions import Action, GoTo, Idle, Inspect
from planner.auction import AuctionBidder
from planner.backpressure import LinkPressure
from planner.consensus import TaskConsensus, heard_after
from planner.knowledge import (
    Method,
    TaskView,
    adopt_orphans,
    check_method,
    read_targets,
    read_tasks,
    task_for_target,
    vehicle_entity,
)
from planner.leadership import (
    current_leader,
    given_up_peers,
    read_claims,
    released_peers,
    suspected_peers,
    writer_terms,
)
from planner.tsp import DEFAULT_SA_ITERATIONS, distance_m
from planner.visit_order import PlanRecord, check_position, order_visits
from planner.witness import SilenceWitness
from wm_client.api import (
    LinkBusy,
    PeerLiveness,
    RequestTimeout,
    ServerUnreachable,
    WorldModel,
)
from wm_client.model import EntityRef, NewValue, check_entity_id
from wm_client.vocabulary import CLASSIFICATIONS

DEFAULT_ARRIVAL_TOLERANCE_M = 0.5


class InspectionExecutor:
    """Drives one inspection vehicle through the tasks assigned to it.

    Its tasks are those whose latest ``assignee`` is this vehicle, whose target's
    position is known and whose target is not classified (nor the task done) in its
    own world model.

    * ``efficient`` / ``improved``: the tasks are ordered by an open-path TSP from the
      vehicle's position (exact up to eight, annealing beyond), recomputed whenever the
      set changes, and executed first-in-first-out; a re-plan that puts another target
      first interrupts the current transit.
    * ``greedy``: head for the nearest assigned target and keep to it until it is
      inspected or taken away.

    ``Inspect`` is returned once the vehicle is within ``arrival_tolerance_m`` of its
    target.

    When its server does not answer (``ServerUnreachable``, ``RequestTimeout``), ``decide``
    repeats its last action and a result ``complete_inspection`` could not write is kept
    and written first on a later call; both are counted in ``errors``.
    """

    def __init__(self, vehicle: str, method: Method, rng: random.Random, *,
                 arrival_tolerance_m: float = DEFAULT_ARRIVAL_TOLERANCE_M,
                 sa_iterations: int = DEFAULT_SA_ITERATIONS,
                 default_leader: str | None = None, guard_s: float = 0.0,
                 inspection_s: float = 0.0, takeover_after_s: float = 0.0) -> None:
        self.vehicle = vehicle_entity(vehicle)
        self.vehicle_id = self.vehicle.split("/", 1)[1]
        self.default_leader = default_leader
        self.guard_s = float(guard_s)
        if not math.isfinite(inspection_s) or inspection_s < 0:
            raise ValueError(f"inspection_s must be >= 0, got {inspection_s}")
        self.inspection_s = float(inspection_s)
        if not math.isfinite(takeover_after_s) or takeover_after_s < 0:
            raise ValueError(f"takeover_after_s must be >= 0, got {takeover_after_s}")
        self.takeover_after_s = float(takeover_after_s)
        self._bidder = AuctionBidder(self.vehicle_id) if method == "auction" else None
        self._consensus = TaskConsensus(self.vehicle_id, leaderless=method == "auction")
        self._given_up: frozenset[str] = frozenset()
        self._released: frozenset[str] = frozenset()
        self._witness = SilenceWitness()
        self.method: Method = check_method(method)
        if not math.isfinite(arrival_tolerance_m) or arrival_tolerance_m < 0:
            raise ValueError(f"arrival_tolerance_m must be >= 0, got {arrival_tolerance_m}")
        self.arrival_tolerance_m = float(arrival_tolerance_m)
        self.sa_iterations = sa_iterations
        self._rng = rng
        self._plan: tuple[str, ...] = ()
        self._current: str | None = None
        self._last: Action = Idle()
        self._unsent: dict[str, list[NewValue]] = {}
        self._held: dict[str, tuple[float, str]] = {}
        self._marked: set[str] = set()
        self._adopted: set[str] = set()
        self._terms: dict[str, int] | None = None
        self._in_contact = True
        self._suspected: frozenset[str] = frozenset()
        self._views: dict[str, PeerLiveness] = {}
        self._catch_up_until_s = -math.inf
        self._regained_s = -math.inf
        self._contact_since: dict[str, float] = {}
        self._leader: str | None = None
        self.replans = 0
        self.plan_log: list[PlanRecord] = []
        """Every ordering computed (efficient and improved; greedy orders nothing)."""
        self.errors = 0
        self.pressure = LinkPressure(f"executor {vehicle}")
        """When the link refused this vehicle's results (they wait in ``unsent``)."""
        self.results_dropped = 0
        self.holds = 0
        self.vote_waits = 0
        """Decisions at a target spent waiting for the team's votes (``planner.consensus``)."""
        self.catch_up_waits = 0
        """Decisions at a target spent catching up after contact came back (``decide``)."""

    @property
    def plan(self) -> tuple[str, ...]:
        """The current visiting order (target ids); for greedy, just the current goal."""
        return self._plan

    @property
    def current(self) -> str | None:
        """The target the vehicle was last sent to or told to inspect."""
        return self._current

    @property
    def unsent(self) -> tuple[str, ...]:
        """Targets whose inspection result still waits to be written."""
        return tuple(self._unsent)

    def decide(self, now_s: float, wm: WorldModel, position: Sequence[float]) -> Action:
        """What to do now, from the vehicle's world model and its ``position`` (metres).

        With a ``default_leader`` the executor follows the leader of the highest term it
        knows and only works while in contact with it: when it suspects the leader it
        holds position (``Idle``), since the leader may be giving its tasks to others.
        It votes on every open task (``planner.consensus``) and starts one only when
        every inspection peer it has not given up on votes for the fact that gives the
        task to it; until then it waits at the target (``Idle``, counted in
        ``vote_waits``). On ``Inspect`` it marks the task in progress.

        A vehicle that lost contact (with its leader; leaderless: with a majority) and
        regains it starts no task for the suspicion time of the peers it hears again
        (it waits at its target, counted in ``catch_up_waits``): what they did meanwhile
        (a start, a result, a newer plan) is still on its way in the link's repair, and
        the votes it holds from before the cut would let it start a task that another
        vehicle took over and finished while it was away. A task whose every required
        vote was written since contact came back may start at once: those voters agreed
        knowing what happened meanwhile.
        """
        here = check_position(position)
        try:
            self._flush(now_s, wm)
            self._read_leadership(now_s, wm)
            if self.default_leader is not None:
                adopt_orphans(wm, self._suspected, self._adopted)
            tasks = read_tasks(wm, self._terms)
            if self.default_leader is not None:
                self._consensus.read(wm, tasks)
            self._settle_held(now_s, wm)
            mine = self._my_targets(wm, tasks)
            if self._bidder is not None and self._in_contact:
                path = self._bidder.update(now_s, wm, here, mine, self._given_up,
                                           locked=frozenset(self._marked) & set(mine),
                                           promised=self._consensus.auction_promises(
                                               wm, mine))
                mine = {t: mine[t] for t in path}
                self._plan = tuple(path)
            if self.default_leader is not None:
                self._vote(now_s, wm)
            if not self._in_contact:
                self.holds += 1
                self._plan, self._current = (), None
                self._last = Idle()
                return self._last
            ready = frozenset(t for t in self._plan if self._bidder is not None
                              and self._consensus.secured(wm, task_for_target(t)))
            action = self._choose(here, mine, ready)
            if isinstance(action, Inspect) and action.target not in self._marked:
                if now_s < self._catch_up_until_s and not self._consensus.voted_since(
                        wm, task_for_target(action.target), self._regained_s):
                    self.catch_up_waits += 1
                    action = Idle()
                else:
                    action = self._start(now_s, wm, action)
        except (ServerUnreachable, RequestTimeout):
            self.errors += 1
            return self._last
        except LinkBusy as exc:  # a mark or bid did not go out: act on it next time
            self.pressure.busy(now_s, len(self._unsent), exc.retry_after_s)
            return self._last
        self._last = action
        return self._last

    # ------------------------------------------------------------------ consensus
    def _vote(self, now_s: float, wm: WorldModel) -> None:
        """Write this vehicle's votes (those that changed); a busy link keeps them for the
        next call."""
        try:
            self._consensus.vote(now_s, wm)
        except LinkBusy as exc:
            self.pressure.busy(now_s, len(self._unsent), exc.retry_after_s)

    def _start(self, now_s: float, wm: WorldModel, action: Inspect) -> Action:
        """Start inspecting ``action.target`` if the team agrees it is ours (see
        ``decide``), marking it in progress; otherwise wait where we are."""
        task = task_for_target(action.target)
        if self.default_leader is not None and not self._consensus.secured(wm, task):
            self.vote_waits += 1
            return Idle()
        wm.assert_values([NewValue(task, "inProgressBy", EntityRef(self.vehicle), now_s)])
        if self.default_leader is not None:  # only once the mark is written: a write that
            self._consensus.lock(task)       # failed must not pin our vote to this task
        self._marked.add(action.target)
        return action

    def _read_leadership(self, now_s: float, wm: WorldModel) -> None:
        if self.default_leader is None:
            return
        views = wm.liveness()
        was_in_contact, was_suspected = self._in_contact, self._suspected
        self._views = {v.peer: v for v in views}
        for view in views:  # since when each peer has been heard without a suspicion
            if view.suspected:
                self._contact_since.pop(view.peer, None)
            else:
                self._contact_since.setdefault(view.peer, now_s)
        self._suspected = suspected_peers(views)
        self._witness.observe(now_s, views)  # a silence counts only if others were heard
        self._given_up = self._witness.witnessed(now_s, views,
                                                 given_up_peers(views, self.guard_s))
        self._released = self._given_up & released_peers(views, self.guard_s,
                                                         self.inspection_s,
                                                         self.takeover_after_s)
        self._consensus.given_up, self._consensus.released = self._given_up, self._released
        self._consensus.shared_store = not views
        if self._bidder is not None:  # leaderless: in contact while hearing a majority
            heard = sum(1 for v in views if not v.suspected) + 1
            self._in_contact = not views or 2 * heard > len(views) + 1
        else:
            claims = read_claims(wm)
            self._terms = writer_terms(claims, self.default_leader)
            leader = current_leader(claims, self.default_leader).vehicle
            self._leader = leader
            self._in_contact = leader == self.vehicle_id or leader not in self._suspected
        if self._in_contact and not was_in_contact:
            regained = [v for v in views if v.peer in was_suspected and not v.suspected]
            if regained:
                self._catch_up_until_s = now_s + max(v.suspect_after_s for v in regained)
                self._regained_s = now_s


    def _still_mine(self, wm: WorldModel, target: str) -> bool:
        classified = wm.latest(target, "classification") is not None
        if self._bidder is not None:  # the newest in-progress mark decides, then the bids
            mark = wm.latest(task_for_target(target), "inProgressBy")
            marker = mark.value.id if mark is not None and isinstance(mark.value, EntityRef) \
                else None
            if marker is not None and marker != self.vehicle \
                    and marker.split("/", 1)[1] not in self._suspected:
                return False
            return not classified and (marker == self.vehicle or self._bidder.winner(
                wm, target, self._given_up) in (None, self.vehicle_id))
        task = read_tasks(wm, self._terms).get(task_for_target(target))
        return not classified and (self.default_leader is None or task is None
                                   or task.assignee == self.vehicle)

    def _settle_held(self, now_s: float, wm: WorldModel) -> None:
        """Results held back (every result waits for ``_result_may_go``): written once in
        contact and the task is ours again; dropped once the target is classified or
        another vehicle has started it after us (leaderless: one not given up on), and
        then our vote is freed to follow that inspector (``planner.consensus``)."""
        if not self._held or not self._in_contact:
            return
        tasks = read_tasks(wm, self._terms)
        idle = not self._plan
        for target, (done_s, label) in list(self._held.items()):
            task = tasks.get(task_for_target(target))
            marker = task.in_progress_by if task is not None else None
            if self._bidder is not None and marker not in (None, self.vehicle) and not (
                    idle and marker is not None and marker.split("/", 1)[1] in self._released):
                # leaderless: another vehicle marked it after us; a given-up one may be
                # cut off with its own result: write ours only when nothing else is left
                if wm.latest(target, "classification") is not None \
                        or marker.split("/", 1)[1] not in self._given_up:
                    self._drop_held(target)
                continue
            if self._still_mine(wm, target):
                if self._result_may_go(now_s, wm, target, done_s):
                    del self._held[target]
                    self._write_result(done_s, wm, target, label)
            elif wm.latest(target, "classification") is not None or (
                    task is not None and task.in_progress_by not in (None, self.vehicle)):
                self._drop_held(target)

    def _drop_held(self, target: str) -> None:
        del self._held[target]
        self.results_dropped += 1
        self._consensus.unlock(task_for_target(target))

    def _choose(self, here: tuple[float, ...], mine: dict[str, tuple[float, ...]],
                ready: frozenset[str] = frozenset()) -> Action:
        if not mine:
            self._plan, self._current = (), None
            return Idle()
        if self._bidder is not None:  # the first task the team agrees is ours, if any
            goal = next((t for t in self._plan if t in ready), self._plan[0])
            self._current = goal
        elif self.method == "greedy":
            if self._current not in mine:
                self._current = min(sorted(mine), key=lambda t: distance_m(here, mine[t]))
            goal = self._current
            self._plan = (goal,)
        else:
            if set(self._plan) != set(mine):
                self._plan = self._order(here, mine)
                self.replans += 1
            goal = self._plan[0]
            self._current = goal
        if distance_m(here, mine[goal]) <= self.arrival_tolerance_m:
            return Inspect(goal)
        return GoTo(goal, mine[goal])

    def complete_inspection(self, now_s: float, wm: WorldModel, target: str, label: str) -> None:
        """Write ``target``'s classification ``label``, who classified it, and its task done."""
        check_entity_id(target)
        if label not in CLASSIFICATIONS:
            raise ValueError(f"classification must be one of {', '.join(CLASSIFICATIONS)}, "
                             f"not {label!r}")
        if self._current == target:
            self._current = None
        if self.default_leader is not None:  # written by ``decide`` once it may go
            self._held[target] = (now_s, label)
            return
        self._write_result(now_s, wm, target, label)

    def _result_may_go(self, now_s: float, wm: WorldModel, target: str, done_s: float
                       ) -> bool:
        """A result of ours is written only while the team still agrees the task is ours
        (``planner.consensus``) and once every peer that could give the task to another
        vehicle (the leader; leaderless, or when this vehicle leads itself: the inspection
        peers not given up on, and a majority of the team with us, so a vehicle cut off
        from all holds its results)
        was heard after the inspection ended, so the link worked after it; a peer heard
        again after a suspicion since then must have been heard for its own suspicion
        time (the link's repair brings what changed meanwhile: another vehicle may have
        taken the task over while we were cut off)."""
        if not self._consensus.still_ours(wm, task_for_target(target)):
            return False
        if self._bidder is not None or self._leader == self.vehicle_id:
            # nobody above us: a majority of the team must have been heard after it
            required = set(self._consensus.voters(wm))
            heard = sum(1 for v in self._views.values()
                        if v.last_heard_s is not None and v.last_heard_s > done_s)
            if self._views and 2 * (heard + 1) <= len(self._views) + 1:
                return False
        else:
            required = {self._leader} if self._leader is not None else set()
        return heard_after(required, self._views, self._contact_since, done_s, now_s)

    def _write_result(self, now_s: float, wm: WorldModel, target: str, label: str) -> None:
        task = task_for_target(target)
        values = [NewValue(target, "classification", label, now_s),
                  NewValue(target, "classifiedBy", EntityRef(self.vehicle), now_s)]
        done = NewValue(task, "taskState", "done", now_s)
        try:
            if wm.latest(task, "type") is None:
                values += [NewValue(task, "type", "InspectionTask", now_s),
                           NewValue(task, "target", EntityRef(target), now_s)]
            wm.assert_values([*values, done])
            self.pressure.free(now_s, len(self._unsent))
        except (ServerUnreachable, RequestTimeout, LinkBusy) as exc:
            if isinstance(exc, LinkBusy):
                self.pressure.busy(now_s, len(self._unsent) + 1, exc.retry_after_s)
            else:
                self.errors += 1
            # the task's type may be unknown to the server: send it again (harmless)
            self._unsent[target] = [*values[:2], NewValue(task, "type", "InspectionTask", now_s),
                                    NewValue(task, "target", EntityRef(target), now_s), done]

    def _flush(self, now_s: float, wm: WorldModel) -> None:
        """Write the results that waited; a busy link keeps the rest for later."""
        for target in list(self._unsent):
            try:
                wm.assert_values(self._unsent[target])
            except LinkBusy as exc:
                self.pressure.busy(now_s, len(self._unsent), exc.retry_after_s)
                return
            del self._unsent[target]
            self.pressure.free(now_s, len(self._unsent))

    def _order(self, here: tuple[float, ...], mine: dict[str, tuple[float, ...]]
               ) -> tuple[str, ...]:
        order, record = order_visits(here, mine, self._rng, self.sa_iterations)
        self.plan_log.append(record)
        return order

    def _my_targets(self, wm: WorldModel, known: Mapping[str, TaskView]
                    ) -> dict[str, tuple[float, ...]]:
        targets = read_targets(wm)
        out: dict[str, tuple[float, ...]] = {}
        suspected = self._suspected
        tasks = dict(known)
        if self._bidder is not None:  # auction: every known target is open to bids
            for target in targets:
                task_id = task_for_target(target)
                tasks.setdefault(task_id, TaskView(task_id, target, self.vehicle, None))
        orphaned: dict[str, tuple[float, ...]] = {}
        for task in tasks.values():
            if task.target is None or task.state == "done" or (task.assignee != self.vehicle \
                    and self._bidder is None):
                continue
            inspector = task.in_progress_by
            view = targets.get(task.target)
            if view is None or view.classification is not None or \
                    view.entity in self._unsent or view.entity in self._held:
                continue
            if inspector is not None and inspector != self.vehicle:
                if inspector.split("/", 1)[1] not in suspected:
                    continue  # another vehicle is inspecting it
                if self._bidder is not None:
                    # leaderless: a suspected vehicle may be cut off, not dead, and finish
                    # it; take its inspection only once it is released and nothing else
                    # is left (as leaders do)
                    if inspector.split("/", 1)[1] in self._released:
                        orphaned[view.entity] = view.position
                    continue
            out[view.entity] = view.position
        return out or orphaned

