# Rule: who may start a task is decided by consensus through the world model. Every
# inspection vehicle votes, per task, for the one fact that gives the task to someone in
# its own view (the newest plan's assignment, or the winning bid), as its own replicated
# value; once it has started a task it keeps voting for the fact it started on. A vehicle
# starts a task only when every inspection peer it has not given up on holds a newest
# vote for the very fact that gives the task to it. Pure: reads and writes through ``wm``.
"""Votes on tasks: labels, newest votes per voter, the start condition, what we voted."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from planner.auction import newest_bid_values, newest_per_source, winning_bid
from planner.knowledge import (
    INSPECTION_CAPABILITY,
    TaskView,
    read_targets,
    read_vehicles,
    task_for_target,
)
from wm_client.api import PeerLiveness, WorldModel
from wm_client.model import NewValue, PropertyValue

VOTE = "vote"
"""The Task property a vehicle writes its vote in (a label, see ``fact_label``)."""


def fact_label(pv: PropertyValue) -> str:
    """The label of the fact a vote is for: ``<source>#<seq>``, unique in the team."""
    return f"{pv.source}#{pv.seq}"


def newest_votes(values: Sequence[PropertyValue]) -> dict[str, str]:
    """Voter (bare id) -> the label of its newest vote among a task's ``vote`` values."""
    newest = newest_per_source(values, lambda value: isinstance(value, str))
    return {voter: str(pv.value) for voter, pv in newest.items()}


def missing_votes(votes: Mapping[str, str], label: str, voters: Iterable[str]) -> list[str]:
    """The ``voters`` whose newest vote is not for ``label`` (sorted)."""
    return sorted(v for v in voters if votes.get(v) != label)


@dataclass(frozen=True, slots=True)
class Ballot:
    """A vote: for the fact ``label``, which gives the task to ``owner`` (bare id)."""

    label: str
    owner: str


def ballot_for(pv: PropertyValue, owner: str) -> Ballot:
    """The ballot for the fact ``pv`` that gives its task to ``owner``."""
    return Ballot(fact_label(pv), owner)


@dataclass(frozen=True, slots=True)
class StartCheck:
    """Whether a task may be started: ``missing`` lists the voters still to agree."""

    label: str
    missing: tuple[str, ...]

    @property
    def secured(self) -> bool:
        """True when every required voter's newest vote is for ``label``."""
        return not self.missing


class VoteBook:
    """The votes this vehicle has written (its promises) and the tasks it started.

    ``sync`` writes, in one assert, the votes that differ from the last written ones;
    a task this vehicle started keeps the vote it was started on (``lock``). A vote is a
    promise: the auction never outbids the bid its written vote names (see
    ``planner.auction``), and a started task's vote never changes.
    """

    def __init__(self, vehicle: str) -> None:
        self.vehicle = vehicle
        self.written: dict[str, Ballot] = {}  # task -> the vote the world model holds
        self.locked: dict[str, Ballot] = {}  # task -> the vote it was started on
        self.promised: dict[str, set[str]] = {}  # task -> every other owner voted for
        self.votes_written = 0

    def lock(self, task: str, ballot: Ballot) -> None:
        """This vehicle starts ``task`` on ``ballot``: its vote stays there."""
        self.locked[task] = ballot

    def sync(self, now_s: float, wm: WorldModel, views: Mapping[str, Ballot]) -> None:
        """Write the votes of ``views`` (task -> ballot) that changed; locked tasks keep
        theirs. ``LinkBusy`` propagates with nothing written (retried next call)."""
        wanted = {**views, **self.locked}
        changed = {task: ballot for task, ballot in sorted(wanted.items())
                   if self.written.get(task) != ballot}
        if not changed:
            return
        wm.assert_values([NewValue(task, VOTE, ballot.label, now_s)
                          for task, ballot in changed.items()])
        for task, ballot in changed.items():
            self.written[task] = ballot
            if ballot.owner != self.vehicle:
                self.promised.setdefault(task, set()).add(ballot.owner)
        self.votes_written += len(changed)

    def promised_to(self, task: str) -> frozenset[str]:
        """Every vehicle other than this one that a vote of ours ever gave ``task`` to
        (any of them may have started it on that vote while ours was its newest)."""
        return frozenset(self.promised.get(task, ()))

    def forget(self, tasks: Iterable[str]) -> None:
        """Tasks that are finished: no more votes for them."""
        for task in tasks:
            self.written.pop(task, None)
            self.locked.pop(task, None)
            self.promised.pop(task, None)


def start_check(wm: WorldModel, task: str, label: str, voters: Iterable[str],
                waiting_for: Iterable[str] = ()) -> StartCheck:
    """May this vehicle start ``task``, given to it by the fact labelled ``label``? Every
    one of ``voters`` (the inspection peers not given up on) must hold ``label`` as its
    newest vote, and ``waiting_for`` (peers given up on that a vote of ours once gave
    the task to, not yet released: they may be inspecting it out of reach) must be
    empty."""
    votes = newest_votes(wm.history(task, VOTE))
    missing = set(missing_votes(votes, label, voters)) | set(waiting_for)
    return StartCheck(label, tuple(sorted(missing)))


class TaskConsensus:
    """One inspection vehicle's side of the start rule (see the module rule).

    Each round the executor tells it whom it has given up on and released
    (``planner.leadership``), ``read`` finds the deciding fact of every open task,
    ``vote`` writes the votes that changed, and ``secured`` says whether a task may be
    started; ``lock`` keeps a started task's vote. ``leaderless``: the deciding fact is
    the winning bid (auction), else the newest plan's assignment. A task marked in
    progress by a peer not given up on is decided by that peer's own vote (the fact it
    started on): the team then agrees with the inspector, whatever the bids or plans
    did meanwhile, so its result can go out and nobody else can start it.
    """

    def __init__(self, vehicle_id: str, *, leaderless: bool) -> None:
        self.vehicle_id = vehicle_id
        self.leaderless = leaderless
        self.book = VoteBook(vehicle_id)
        self.given_up: frozenset[str] = frozenset()
        self.released: frozenset[str] = frozenset()
        self.shared_store = False
        """No link (no liveness views): the team shares one store and needs no votes."""
        self.deciding: dict[str, Ballot] = {}
        """Open task -> the fact that gives it to someone in our view, and to whom."""

    def read(self, wm: WorldModel, tasks: Mapping[str, TaskView]) -> None:
        """Find the deciding fact of every open task this vehicle knows as a Task (a
        classified target or a done task is not open; an unknown task cannot be voted
        on). Votes for tasks no longer open are forgotten (an open task without a deciding
        fact keeps the vote written last)."""
        out: dict[str, Ballot] = {}
        open_tasks: set[str] = set()
        for view in read_targets(wm).values():
            task_id = task_for_target(view.entity)
            task = tasks.get(task_id)
            if view.classification is not None or task is None or task.state == "done":
                continue
            open_tasks.add(task_id)
            inspector = _inspector(wm, task, self.vehicle_id, self.given_up)
            if inspector is not None:
                out[task_id] = inspector
            elif self.leaderless:
                bid = winning_bid(wm.history(task_id, "bid"), self.given_up)
                if bid is not None:
                    out[task_id] = ballot_for(bid, bid.source)
            elif task.plan is not None and task.assignee is not None:
                out[task_id] = ballot_for(task.plan, task.assignee.split("/", 1)[1])
        self.deciding = out
        self.book.forget([t for t in {*self.book.written, *self.book.locked}
                          if t not in open_tasks])

    def vote(self, now_s: float, wm: WorldModel) -> None:
        """Write the votes that changed (``LinkBusy`` propagates, nothing written)."""
        self.book.sync(now_s, wm, self.deciding)

    def voters(self, wm: WorldModel) -> frozenset[str]:
        """The inspection peers whose votes a start needs: every inspection-capable
        vehicle this one knows, less itself and the peers it has given up on (none on a
        shared store: every vehicle reads the same facts at once)."""
        return self._inspection_peers(wm) - self.given_up

    def _inspection_peers(self, wm: WorldModel) -> frozenset[str]:
        if self.shared_store:
            return frozenset()
        me = "vehicle/" + self.vehicle_id
        return frozenset(
            v.entity.split("/", 1)[1] for v in read_vehicles(wm).values()
            if INSPECTION_CAPABILITY in v.capabilities and v.entity != me)

    def secured(self, wm: WorldModel, task: str) -> bool:
        """True if the team agrees ``task`` is this vehicle's: the fact that gives it to
        us has every required vote, and no peer we once voted it to is given up on but
        not yet released (it may be inspecting it out of our reach)."""
        ballot = self.deciding.get(task)
        if ballot is None or ballot.owner != self.vehicle_id:
            return False
        pending = (self.book.promised_to(task) & self.given_up) - self.released
        return start_check(wm, task, ballot.label, self.voters(wm), pending).secured

    def voted_since(self, wm: WorldModel, task: str, since_s: float) -> bool:
        """True if every inspection peer, given up on or not, wrote its newest vote on
        ``task`` at or after ``since_s`` (mission time). (A peer still given up on just
        after a heal may be the very one that took the task over.)"""
        newest = newest_per_source(wm.history(task, VOTE), lambda value: isinstance(value, str))
        return all(voter in newest and newest[voter].timestamp_s >= since_s
                   for voter in self._inspection_peers(wm))

    def still_ours(self, wm: WorldModel, task: str) -> bool:
        """True if a task this vehicle started is still agreed to be its own: ``secured``,
        or every required voter's newest vote is still for the fact it was started on
        (the deciding fact may have gone meanwhile: a bidder withdraws its bid on a task
        whose result it holds)."""
        if self.secured(wm, task):
            return True
        ballot = self.book.locked.get(task)
        if ballot is None:
            return False
        pending = (self.book.promised_to(task) & self.given_up) - self.released
        return start_check(wm, task, ballot.label, self.voters(wm), pending).secured

    def lock(self, task: str) -> None:
        """This vehicle starts ``task`` (``secured``): its vote stays where it is."""
        self.book.lock(task, self.deciding[task])

    def unlock(self, task: str) -> None:
        """This vehicle gave its inspection of ``task`` up (its result dropped): its vote
        may follow the team again."""
        self.book.locked.pop(task, None)

    def auction_promises(self, wm: WorldModel, open_targets: Iterable[str]) -> frozenset[str]:
        """Open targets this vehicle must not outbid on: its written vote names another
        bidder's current bid, and that bidder is not released."""
        out = set()
        for target in open_targets:
            task = task_for_target(target)
            ballot = self.book.written.get(task)
            if ballot is None or ballot.owner == self.vehicle_id \
                    or ballot.owner in self.released:
                continue
            bid = newest_bid_values(wm.history(task, "bid")).get(ballot.owner)
            if bid is not None and fact_label(bid) == ballot.label:
                out.add(target)
        return frozenset(out)


def _inspector(wm: WorldModel, task: TaskView, me: str, given_up: frozenset[str]
               ) -> Ballot | None:
    """The ballot of the peer (not ``me``, not given up on) that marked ``task`` in
    progress: its own newest vote, if it reached us."""
    if task.in_progress_by is None:
        return None
    marker = task.in_progress_by.split("/", 1)[1]
    if marker == me or marker in given_up:
        return None
    label = newest_votes(wm.history(task.entity, VOTE)).get(marker)
    return None if label is None else Ballot(label, marker)


def heard_after(required: Iterable[str], views: Mapping[str, PeerLiveness],
                contact_since: Mapping[str, float], done_s: float, now_s: float) -> bool:
    """True if every ``required`` peer with a liveness view was heard after ``done_s``
    and, if it was suspected since (``contact_since``: since when it has been heard
    without a suspicion), has been heard again for its own suspicion time by ``now_s``.
    A peer without a view is not on a link of ours (no link at all: one shared store)."""
    for peer in required:
        view = views.get(peer)
        if view is None:
            continue
        since = contact_since.get(peer)
        if since is None or view.last_heard_s is None or view.last_heard_s <= done_s:
            return False
        if since > done_s and now_s - since < view.suspect_after_s:
            return False
    return True
