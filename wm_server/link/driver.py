# Rule: the live driver of the link inside `auvwm server`. Its thread is the only one that
# talks to the link: it publishes this vehicle's packet at each of its TDMA slots and feeds
# packets heard on `<prefix>/link/in/*` to the service. Zenoh callbacks only enqueue.
"""LinkDriver, the ``--link`` options of ``auvwm server``, and the ``--interest`` syntax."""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import math
import queue
import threading
from dataclasses import dataclass
from typing import Any

from wm_client.clock import Clock, MissionClock
from wm_client.interest import Interest
from wm_client.model import InvalidKnowledge, check_vehicle_id
from wm_client.transport import Closeable, IncomingQuery, Session
from wm_server.arg_types import non_negative_float
from wm_server.link.flags import add_channel_arguments, channel_settings, schedule_from_settings
from wm_server.link.tdma import TdmaSchedule
from wm_server.service import WorldModelService

LOG = logging.getLogger("wm_server.link.driver")


def parse_interest(text: str) -> Interest:
    """Parse ``[CLASS|*][:PROP[,PROP...]][@ENTITY_GLOB]`` into an Interest.

    ``Target`` (every property of targets), ``Task:assignee``, ``*:position@vehicle/*``,
    ``*`` (everything). InvalidKnowledge names the unknown class or property.
    """
    spec = text.strip()
    if not spec:
        raise InvalidKnowledge("empty interest")
    glob: str | None = None
    if "@" in spec:
        spec, glob = spec.split("@", 1)
        if not glob:
            raise InvalidKnowledge(f"interest {text!r}: empty entity glob after '@'")
    cls_part, colon, props_part = spec.partition(":")
    cls = None if cls_part in ("", "*") else cls_part
    props = tuple(p.strip() for p in props_part.split(",") if p.strip())
    if colon and not props:
        raise InvalidKnowledge(f"interest {text!r}: empty property list after ':'")
    return Interest(cls, props, glob)


def _high_water(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def parse_team(text: str) -> list[str]:
    """``"sauv1,iauv1,iauv2"`` -> ids (the TDMA slot order; give it identically everywhere)."""
    team = [check_vehicle_id(v.strip()) for v in text.split(",") if v.strip()]
    if len(set(team)) != len(team):
        raise InvalidKnowledge(f"duplicate vehicle in --team {text!r}")
    return team


@dataclass(frozen=True, slots=True)
class _Heard:
    key: str
    data: bytes


class LinkDriver:
    """Runs one vehicle's side of the acoustic link over Zenoh.

    Publishes ``service.link_packet(now_s, max_packet_bytes)`` on
    ``<prefix>/link/out/<vehicle>`` at the start of each of this vehicle's slots of
    ``schedule`` (mission time from ``clock``), and hands each payload heard on
    ``<prefix>/link/in/<source>`` to ``service.link_receive``. Payloads from an unknown
    source, from itself, or larger than the MTU are dropped and counted. Counters answer
    on ``<prefix>/<vehicle>/link/stats`` (JSON).
    """

    def __init__(
        self,
        service: WorldModelService,
        session: Session,
        clock: Clock,
        *,
        schedule: TdmaSchedule,
        prefix: str = "auvwm",
    ) -> None:
        if service.vehicle not in schedule.vehicles:
            raise InvalidKnowledge(
                f"vehicle {service.vehicle!r} is not in the team {list(schedule.vehicles)}")
        self.service = service
        self.session = session
        self.clock = clock
        self.schedule = schedule
        self.prefix = prefix
        self.vehicle = service.vehicle
        self.max_packet_bytes = schedule.params.max_packet_bytes
        self._time_scale = clock.time_scale if isinstance(clock, MissionClock) else 1.0
        self._inbox: queue.Queue[_Heard | IncomingQuery | None] = queue.Queue(10_000)
        self._stop = threading.Event()
        self._closers: list[Closeable] = []
        self._thread = threading.Thread(target=self._loop, name="link-driver", daemon=True)
        self.counters: dict[str, int] = {
            "slots": 0, "slots_missed": 0, "packets_out": 0, "bytes_out": 0, "packets_in": 0,
            "bytes_in": 0, "values_new": 0, "dropped_unknown_source": 0,
            "dropped_oversized": 0, "dropped_queue_full": 0, "publish_errors": 0,
        }
        self._lock = threading.Lock()

    def start(self) -> LinkDriver:
        """Subscribe to the link and start the slot loop."""
        self._closers.append(self.session.subscribe(f"{self.prefix}/link/in/*", self._on_sample))
        self._closers.append(self.session.serve(
            f"{self.prefix}/{self.vehicle}/link/stats", self._on_query))
        self._thread.start()
        LOG.info("link_started", extra={"slot_s": round(self.schedule.slot_s, 3),
                                        "cycle_s": round(self.schedule.cycle_s, 3),
                                        "team": list(self.schedule.vehicles)})
        return self

    def close(self) -> None:
        """Stop the loop and undeclare the subscriptions (the session stays open)."""
        self._stop.set()
        with contextlib.suppress(queue.Full):
            self._inbox.put_nowait(None)
        if self._thread.is_alive():
            self._thread.join(5.0)
        for closer in self._closers:
            closer.close()
        self._closers.clear()

    def stats(self) -> dict[str, Any]:
        """The driver's counters."""
        with self._lock:
            return {"vehicle": self.vehicle, "now_s": self.clock.now_s(), **self.counters}

    # --- Zenoh callbacks: enqueue only --------------------------------------------------
    def _on_sample(self, key: str, data: bytes) -> None:
        try:
            self._inbox.put_nowait(_Heard(key, data))
        except queue.Full:
            with self._lock:
                self.counters["dropped_queue_full"] += 1

    def _on_query(self, query: IncomingQuery) -> None:
        try:
            self._inbox.put_nowait(query)
        except queue.Full:
            query.drop()

    # --- the loop ------------------------------------------------------------------------
    def _loop(self) -> None:
        schedule = self.schedule
        due_s = schedule.next_slot_start_s(self.vehicle, self.clock.now_s())
        late_limit_s = max(schedule.slot_s - schedule.params.latency_s(self.max_packet_bytes),
                           0.0) + 0.25 * schedule.slot_s
        while not self._stop.is_set():
            now_s = self.clock.now_s()
            if now_s >= due_s:
                if now_s - due_s <= late_limit_s:
                    self._send(now_s)
                else:
                    with self._lock:
                        self.counters["slots_missed"] += 1
                due_s = schedule.next_slot_start_s(self.vehicle, max(now_s, due_s) + 1e-6)
                continue
            wait_s = min(0.25, (due_s - now_s) / self._time_scale)
            try:
                item = self._inbox.get(timeout=max(wait_s, 0.0))
            except queue.Empty:
                continue
            if item is None:
                continue
            if isinstance(item, IncomingQuery):
                self._answer(item)
            else:
                self._receive(item)

    def _send(self, now_s: float) -> None:
        with self._lock:
            self.counters["slots"] += 1
        data = self.service.link_packet(now_s, self.max_packet_bytes)
        if not data:
            return
        try:
            self.session.put(f"{self.prefix}/link/out/{self.vehicle}", data)
        except Exception:
            LOG.exception("link_publish_failed")
            with self._lock:
                self.counters["publish_errors"] += 1
            return
        with self._lock:
            self.counters["packets_out"] += 1
            self.counters["bytes_out"] += len(data)

    def _receive(self, heard: _Heard) -> None:
        source = heard.key.rsplit("/", 1)[-1]
        if source == self.vehicle or source not in self.schedule.vehicles:
            with self._lock:
                self.counters["dropped_unknown_source"] += 1
            LOG.warning("link_packet_dropped", extra={"reason": "unknown_source",
                                                      "source": source})
            return
        if len(heard.data) > self.max_packet_bytes:
            with self._lock:
                self.counters["dropped_oversized"] += 1
            LOG.warning("link_packet_dropped", extra={"reason": "oversized", "source": source,
                                                      "packet_bytes": len(heard.data)})
            return
        new = self.service.link_receive(heard.data, self.clock.now_s())
        with self._lock:
            self.counters["packets_in"] += 1
            self.counters["bytes_in"] += len(heard.data)
            self.counters["values_new"] += new

    def _answer(self, query: IncomingQuery) -> None:
        try:
            query.reply(json.dumps(self.stats()).encode())
        except Exception:
            LOG.debug("link_stats_reply_failed", exc_info=True)


# --- the hook wm_server.daemon looks for ---------------------------------------------------
def add_link_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``--link`` options of ``auvwm server``."""
    group = parser.add_argument_group("link")
    group.add_argument("--link", action="store_true",
                       help="run the acoustic link driver (TDMA slots over Zenoh)")
    group.add_argument("--team", default=None, metavar="V1,V2,...",
                       help="every vehicle of the team, in TDMA slot order (same everywhere)")
    group.add_argument("--team-key-file", default=None, metavar="FILE",
                       help="file holding the team's packet-authentication key")
    group.add_argument("--interest", action="append", default=[], metavar="PATTERN",
                       help="what to ask peers for: CLASS, CLASS:PROP[,PROP], *:PROP@GLOB "
                            "(repeat; none = nothing)")
    group.add_argument("--heartbeat-s", type=non_negative_float, default=0.0, metavar="S",
                       help="longest silence between this vehicle's packets; 0 (default) "
                            "sends a packet in every own TDMA slot, which costs no channel "
                            "capacity (the slot is reserved) and lets peers tell silence "
                            "from death quickly")
    group.add_argument("--relay", action=argparse.BooleanOptionalAction, default=True,
                       help="forward other vehicles' values that a peer wants and lacks "
                            "(store and forward); --no-relay: send only our own values")
    group.add_argument("--backlog-high-water", type=_high_water, default=1000, metavar="N",
                       help="refuse asserts of reliable values ('busy') while a live peer is "
                            "owed N of ours; 0 never refuses (default: 1000)")
    group.add_argument("--sync-mode", choices=("reliable", "paper-like"), default="reliable",
                       help="reliable: acknowledgements and repair; paper-like: each value "
                            "sent once, nothing acknowledged or repaired (for comparisons)")
    add_channel_arguments(parser, timing_only=True)


def build_link(
    args: argparse.Namespace, service: WorldModelService, session: Session, clock: Clock,
) -> LinkDriver:
    """Make the sync core, attach it to ``service``, declare interests, return the driver."""
    from wm_server.liveness import tracker_for
    from wm_server.sync.auth import load_team_key
    from wm_server.sync.core import SyncCore

    if not args.team or not args.team_key_file:
        raise InvalidKnowledge("--link needs --team and --team-key-file")
    team = parse_team(args.team)
    if service.vehicle not in team:
        raise InvalidKnowledge(f"--team {args.team!r} does not include {service.vehicle!r}")
    interests = [parse_interest(i) for i in args.interest]
    schedule = schedule_from_settings(team, channel_settings(args, {}))
    key = load_team_key(args.team_key_file)
    heartbeat_s = float(getattr(args, "heartbeat_s", 0.0))
    if not math.isfinite(heartbeat_s) or heartbeat_s < 0:
        raise InvalidKnowledge(f"--heartbeat-s must be >= 0, got {heartbeat_s}")
    liveness = tracker_for(service.vehicle, team, cycle_s=schedule.cycle_s,
                           slot_s=schedule.slot_s, heartbeat_s=heartbeat_s,
                           start_s=clock.now_s())
    high_water = getattr(args, "backlog_high_water", 1000)
    sync = SyncCore(service.vehicle, key, class_of=service.entity_class, roster=sorted(team),
                    heartbeat_s=heartbeat_s, on_heard=liveness.heard,
                    max_future_s=service.max_future_s, relay=getattr(args, "relay", True),
                    high_water_values=high_water if high_water > 0 else None,
                    repair=getattr(args, "sync_mode", "reliable") == "reliable")
    service.liveness_tracker = liveness
    service.attach_sync(sync, schedule.params.max_packet_bytes)
    if interests:
        service.declare_interest(interests)
    return LinkDriver(service, session, clock, schedule=schedule, prefix=args.prefix)


def start_link(
    args: argparse.Namespace, service: WorldModelService, session: Session, clock: Clock,
) -> LinkDriver | None:
    """Start the link driver if ``--link`` was given (called by wm_server.daemon)."""
    if not getattr(args, "link", False):
        return None
    try:
        driver = build_link(args, service, session, clock)
    except ValueError as exc:  # InvalidKnowledge, TeamKeyError, ChannelParamsError
        LOG.error("bad_options", extra={"error": f"--link: {exc}"})
        raise SystemExit(2) from None
    return driver.start()
