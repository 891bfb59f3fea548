# Rule: the live driver of one vehicle's WorldModelService. It owns the process's
# resources (store, Zenoh session, request lanes, SPARQL worker, signal handlers) and
# nothing else: Zenoh callbacks only queue queries, each lane's workers run them against
# the service, and SIGINT/SIGTERM close everything and exit 0 within SHUTDOWN_GRACE_S.
"""The ``auvwm server`` daemon: a vehicle's world model served over Zenoh."""

from __future__ import annotations

import argparse
import gc
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from typing import Protocol

from wm_client.clock import DEFAULT_MAX_FUTURE_S, Clock, MissionClock
from wm_client.interest import Interest
from wm_client.model import InvalidKnowledge, check_vehicle_id
from wm_client.transport import Admission, Closeable, Session, TransportError
from wm_server.api_auth import AuthFileError, load_api_users
from wm_server.arg_types import (
    background_cpus,
    endpoint,
    finite_float,
    non_negative_float,
    positive_float,
    positive_int,
    vehicle_id,
)
from wm_server.change_publisher import ChangePublisher
from wm_server.interest_file import InterestFileError, read_interests, write_interests
from wm_server.json_log import add_log_level_argument, configure_logging
from wm_server.link.driver import start_link
from wm_server.mission_timing import MissionTimingError, resolve_timing
from wm_server.request_lanes import RequestRouter
from wm_server.requests import OPS, handle_request
from wm_server.service import WorldModelService
from wm_server.sparql_runner import DEFAULT_TIMEOUT_S, SparqlRunner
from wm_server.store.durable import DurableStore
from wm_server.store.group_commit import DURABILITY
from wm_server.store.sparql import MAX_ROWS

LOG = logging.getLogger("wm_server.daemon")
SHUTDOWN_GRACE_S = 4.0
"""After SIGTERM/SIGINT the process is gone within this many seconds, whatever hangs."""
SWITCH_INTERVAL_S = 0.0005
"""GIL switch interval of the daemon (Python's default is 5 ms): a thread answering
`latest` or driving the link waits at most this long for one doing CPU-heavy work
(indexing, a large assert)."""
DEFAULT_LISTEN = "tcp/127.0.0.1:7447"
SNAPSHOT_DIR = "query-snapshots"
"""Under the data dir: the read-only store copies SPARQL queries run against."""
GC_THRESHOLDS = (50_000, 20, 20)
"""Cyclic-GC thresholds of the daemon. A batched assert allocates tens of thousands of
short-lived containers (decoded items, PropertyValues, reply rows); with Python's default
(700, 10, 10) that triggers dozens of collections per request, and the older generations
hold the store's whole in-memory index. Nothing the server keeps relies on cycles being
freed promptly, so collecting less often only trades a little memory for CPU."""


class Stoppable(Protocol):
    """Anything started alongside the server that must be closed on shutdown."""

    def close(self) -> None:
        """Release it."""
        ...


ExtraStartup = Callable[[WorldModelService, Session, Clock], Stoppable | None]
"""Hook for the live link driver: called once the service and session are up; what it
returns is closed (before the session) at shutdown."""


def add_server_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``auvwm server``."""
    parser.add_argument("--vehicle", type=vehicle_id, required=True,
                        help="this vehicle's id, e.g. iauv1")
    parser.add_argument("--data-dir", required=True, help="directory of the durable store")
    parser.add_argument("--listen", type=endpoint, default=DEFAULT_LISTEN, metavar="ENDPOINT",
                        help=f"Zenoh endpoint to listen on (default {DEFAULT_LISTEN}: this "
                             "host only; listen wider only with --auth)")
    parser.add_argument("--auth", default=None, metavar="FILE",
                        help="API users file (TOML, see `auvwm auth init`): refuse sessions "
                             "without credentials and give each user its role's rights "
                             "(planner, observer, server, link); see docs/security.md")
    parser.add_argument("--prefix", default="auvwm", help="first chunk of every key")
    add_log_level_argument(parser)
    parser.add_argument("--mission-start", type=finite_float, default=None, metavar="EPOCH",
                        help="wall-clock epoch seconds of mission time 0 (default: the one "
                             "kept in the data dir, else now; the one in use is kept there)")
    parser.add_argument("--time-scale", type=positive_float, default=None, metavar="K",
                        help="mission seconds per wall second (default: the data dir's, "
                             "else 1)")
    parser.add_argument("--durability", choices=DURABILITY, default="power",
                        help="power (default): an acknowledged write survives a power loss "
                             "(the log is fsynced first, writers share the fsync); process: "
                             "it survives the process (kill -9) only, and writes are faster")
    parser.add_argument("--background-cpus", type=background_cpus, default="auto",
                        metavar="auto|all|LIST",
                        help="CPUs for the store's background work (indexer, RocksDB "
                             "compaction) and the SPARQL worker, e.g. 1-3: auto (default) "
                             "leaves the lowest CPU out where there are two or more, so "
                             "requests never wait behind that work for a core; all: no "
                             "pinning")
    parser.add_argument("--max-request-bytes", type=positive_int, default=1_048_576,
                        metavar="BYTES",
                        help="largest request payload; bigger ones get a bad_request reply "
                             "before they are copied (default: 1 MiB)")
    parser.add_argument("--sparql-timeout-s", type=positive_float, default=DEFAULT_TIMEOUT_S,
                        metavar="S", help="cancel a SPARQL query after S wall seconds "
                        f"(default: {DEFAULT_TIMEOUT_S:g})")
    parser.add_argument("--sparql-max-rows", type=positive_int, default=MAX_ROWS, metavar="N",
                        help=f"refuse a SPARQL query with more solutions (default: {MAX_ROWS})")
    parser.add_argument("--max-future-s", type=non_negative_float, default=DEFAULT_MAX_FUTURE_S,
                        metavar="S",
                        help="refuse (API) and drop (link) values stamped more than S "
                             "mission seconds after this vehicle's clock (default: "
                             f"{DEFAULT_MAX_FUTURE_S:g})")


def _default_link_startup(args: argparse.Namespace) -> ExtraStartup:
    def startup(service: WorldModelService, session: Session, clock: Clock) -> Stoppable | None:
        return start_link(args, service, session, clock)

    return startup


def _force_exit() -> None:
    LOG.warning("shutdown_forced", extra={
        "after_s": SHUTDOWN_GRACE_S,
        "note": "every acknowledged value is in the write-ahead log; the next start replays it"})
    logging.shutdown()
    os._exit(0)


def check_limits(args: argparse.Namespace) -> None:
    """ValueError if a request or query limit option is out of range."""
    if args.max_request_bytes < 1024:
        raise ValueError(f"--max-request-bytes must be at least 1024, got "
                         f"{args.max_request_bytes}")
    if not args.sparql_timeout_s > 0:
        raise ValueError(f"--sparql-timeout-s must be positive, got {args.sparql_timeout_s}")
    if args.sparql_max_rows < 1:
        raise ValueError(f"--sparql-max-rows must be at least 1, got {args.sparql_max_rows}")


def run_server(args: argparse.Namespace, extra_startup: ExtraStartup | None = None) -> int:
    """Run the daemon until SIGINT/SIGTERM; returns the exit code.

    ``extra_startup(service, session, clock)`` (e.g. the live link driver) runs before the
    request lanes answer (queries wait on them meanwhile); the object it returns is
    closed at shutdown, before the session.
    A signal always ends the process within SHUTDOWN_GRACE_S (a watchdog exits if the
    orderly shutdown is slower, e.g. while the indexer finishes a round).
    """
    handler = configure_logging("server", vehicle=getattr(args, "vehicle", None),
                                level=args.log_level)
    gc.set_threshold(*GC_THRESHOLDS)
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    from wm_server.store import open_store

    try:
        vehicle = check_vehicle_id(args.vehicle)
        check_limits(args)
    except ValueError as exc:
        LOG.error("bad_options", extra={"error": str(exc)})
        return 2
    stop = threading.Event()

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        LOG.info("signal", extra={"signal": signal.Signals(signum).name})
        if not stop.is_set():
            watchdog = threading.Timer(SHUTDOWN_GRACE_S, _force_exit)
            watchdog.daemon = True
            watchdog.start()
        stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)

    started = time.perf_counter()
    data_dir = Path(args.data_dir)
    try:
        store = open_store(data_dir, durability=args.durability,
                           background_cpus=args.background_cpus)
    except Exception as exc:  # a locked, unreadable or corrupt store: say so and stop
        fields = {"data_dir": args.data_dir, "error": f"{type(exc).__name__}: {exc}"}
        if "lock" in str(exc).lower():  # the user's mistake we see most: two servers, one dir
            fields["hint"] = ("another process has this data dir open: is a server for it "
                              "still running? Give each server its own --data-dir")
        LOG.error("store_unavailable", extra=fields)
        return 1
    try:
        try:
            timing, how = resolve_timing(data_dir, start_epoch_s=args.mission_start,
                                         time_scale=args.time_scale, now_epoch_s=time.time())
        except (MissionTimingError, OSError) as exc:
            LOG.error("bad_mission_clock", extra={"error": str(exc)})
            return 2
        clock = MissionClock(timing.start_epoch_s, timing.time_scale)
        handler.clock = clock.now_s
        LOG.info("mission_clock", extra={"source": how,
                                         "mission_start_epoch_s": timing.start_epoch_s,
                                         "time_scale": timing.time_scale})
        service = WorldModelService(vehicle, store, clock=clock,
                                    max_request_bytes=args.max_request_bytes,
                                    max_future_s=args.max_future_s)
        _keep_interests(service, data_dir)
        try:
            admission = _admission(args, vehicle)
        except AuthFileError as exc:
            LOG.error("bad_auth_file", extra={"error": str(exc)})
            return 2
        try:
            session = Session.open(mode="peer", listen=[args.listen],
                                   max_message_bytes=4 * args.max_request_bytes,
                                   admission=admission)
        except (TransportError, ValueError) as exc:
            LOG.error("listen_failed", extra={"endpoint": args.listen, "error": str(exc)})
            return 1
        try:
            return _serve(args, service, session, clock, stop, started, extra_startup)
        finally:
            session.close()
    finally:
        if isinstance(store, DurableStore):
            store.close(index_backlog=False)  # the log keeps the backlog; reopening replays it
        else:
            store.close()
        LOG.info("store_closed")


def _keep_interests(service: WorldModelService, data_dir: Path) -> None:
    """Declare the interests this data directory's server last had, and store every new
    declaration there: a restarted server asks its peers for the same values at once,
    whether or not its clients notice the restart (``wm_server.interest_file``). A
    ``--interest`` given on the command line is declared later and wins."""
    saved: tuple[Interest, ...] | None = None
    try:
        saved = read_interests(data_dir)
        if saved:
            service.declare_interest(saved)
            LOG.info("interests_restored", extra={"interests": len(saved)})
    except (InterestFileError, InvalidKnowledge) as exc:
        LOG.warning("interests_unreadable", extra={
            "error": str(exc), "note": "asking peers for nothing until a client declares"})

    saved_last = [saved]  # what the file holds (None: unknown or no file)

    def save(interests: tuple[Interest, ...]) -> None:
        if interests == saved_last[0]:  # a client re-declaring the same: no disk write
            return
        try:
            write_interests(data_dir, interests)
            saved_last[0] = interests
        except OSError as exc:  # a broken disk: the interests still hold in this process
            LOG.warning("interests_not_saved", extra={"error": str(exc)})

    service.on_interests = save


def _admission(args: argparse.Namespace, vehicle: str) -> Admission | None:
    if args.auth is None:
        host = args.listen.partition("/")[2].rpartition(":")[0].strip("[]")
        if host not in ("127.0.0.1", "::1", "localhost"):
            LOG.warning("unauthenticated", extra={
                "endpoint": args.listen,
                "note": "no --auth: anyone who reaches this endpoint may read and write "
                        "this vehicle's world model (see docs/security.md)"})
        return None
    users = load_api_users(args.auth)
    for warning in users.warnings:
        LOG.warning("auth_file_permissions", extra={"note": warning})
    LOG.info("auth", extra={"users": {name: role for name, role in sorted(users.roles.items())}})
    return users.admission(args.prefix, vehicle)


def _start_sparql(args: argparse.Namespace, service: WorldModelService) -> SparqlRunner | None:
    store = service.store
    if not isinstance(store, DurableStore):
        return None
    # The worker starts with the first query (a vehicle that never queries never pays
    # for it); after that a spare is always warm.
    runner = SparqlRunner(store, Path(args.data_dir) / SNAPSHOT_DIR,
                          timeout_s=args.sparql_timeout_s, max_rows=args.sparql_max_rows,
                          cpus=store.background_cpus)
    service.sparql_runner = runner
    service.extra_stats["sparql"] = runner.stats
    service.extra_stats["durability"] = store.durability_stats
    service.extra_stats["background"] = store.background_stats
    return runner


def _cpus_of(store: object) -> list[int] | None:
    cpus = getattr(store, "background_cpus", None)  # a MemoryStore has no background work
    return None if cpus is None else sorted(cpus)


def _serve(
    args: argparse.Namespace, service: WorldModelService, session: Session, clock: Clock,
    stop: threading.Event, started: float, extra_startup: ExtraStartup | None,
) -> int:
    router = RequestRouter(lambda op, payload: handle_request(service, op, payload),
                           max_request_bytes=args.max_request_bytes)
    service.extra_stats["lanes"] = router.stats
    publisher = ChangePublisher(session, args.prefix, service.vehicle)
    service.extra_stats["changes"] = publisher.stats
    subscription = service.subscribe_batch(publisher.publish_batch)
    runner = _start_sparql(args, service)
    base = f"{args.prefix}/{service.vehicle}/wm"
    served: list[Closeable] = []
    extra: Stoppable | None = None
    try:
        for op in OPS:
            served.append(session.serve(f"{base}/{op}", router.submitter(op),
                                        max_payload_bytes=args.max_request_bytes))
        # Requests wait on their lanes until the link is wired: one answered before the
        # sync core and liveness tracker are attached would see a vehicle without a link
        # (interests dropped; no liveness view, so planners would need no votes). Only
        # `latest`, a store read answered inline, does not wait.
        hook = extra_startup if extra_startup is not None else _default_link_startup(args)
        extra = hook(service, session, clock)
        router.start()
        LOG.info("serving", extra={"key_prefix": base, "endpoint": args.listen,
                                   "values_stored": service.store.count(),
                                   "background_cpus": _cpus_of(service.store),
                                   "ready_in_s": round(time.perf_counter() - started, 3)})
        while not stop.wait(0.5):
            pass
    finally:
        deadline = time.monotonic() + 0.4 * SHUTDOWN_GRACE_S
        for closer in served:
            closer.close()
        if runner is not None:
            runner.close()  # kills a running query: its lane thread gets an error at once
        router.stop(deadline)
        subscription.cancel()
        publisher.close(max(0.0, deadline - time.monotonic()))
        if extra is not None:
            try:
                extra.close()
            except Exception:
                LOG.exception("link_close_failed")
    LOG.info("stopped")
    return 0
