# Rule: a starting daemon answers no request before its link is wired, written as an
# attack: a client's requests arrive while the link start-up is still running (a
# restarted server's clients retry at once). On the previous main they were answered by
# a service without a sync core or liveness tracker: a re-declaration of interests
# vanished (the server then asked its peers for nothing and the live fault test's team
# stalled) and the liveness view was empty (a planner takes that for a shared store and
# needs no votes). Zenoh on 127.0.0.1 in-process; every wait is a condition with a deadline.
"""Requests that reach a starting daemon wait until its link is wired."""

from __future__ import annotations

import argparse
import threading
import time
from collections.abc import Callable
from typing import Any

import pytest

from tests.helpers.waiting import wait_for
from wm_client.client import ZenohClient
from wm_client.clock import ManualClock
from wm_client.interest import Interest
from wm_client.transport import Session
from wm_server.daemon import _serve
from wm_server.liveness import LivenessTracker
from wm_server.service import WorldModelService
from wm_server.store.memory import MemoryStore

from .conftest import RecordingSync

pytestmark = pytest.mark.live

WANTED = (Interest("Task", ("assignee", "vote")),)


def test_requests_during_the_link_start_up_are_answered_by_the_wired_service(
        free_port: Callable[[], int]) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    service = WorldModelService("iauv1", MemoryStore(), clock=ManualClock(500.0))
    session = Session.open(mode="peer", listen=[endpoint])
    sync = RecordingSync("iauv1")
    stop = threading.Event()
    replies: dict[str, Any] = {}
    client = ZenohClient(endpoint, "iauv1", timeout_s=20.0)

    def ask() -> None:  # the client's re-declaration and first liveness read
        client.declare_interest(WANTED)
        replies["liveness"] = client.liveness()

    asker = threading.Thread(target=ask, daemon=True)

    def link_start_up(svc: WorldModelService, _session: Session, _clock: object) -> None:
        asker.start()
        # the request has reached the daemon, and waits: the link is not wired yet
        wait_for(lambda: svc.extra_stats["lanes"]()["fast"]["queued"] >= 1, 20.0,
                 "the client's interest request to reach the starting daemon")
        svc.liveness_tracker = LivenessTracker("iauv1", ["sauv1"], packet_period_s=10.0,
                                               cycle_s=10.0, start_s=500.0)
        svc.attach_sync(sync)

    args = argparse.Namespace(max_request_bytes=1_048_576, prefix="auvwm", listen=endpoint)
    server = threading.Thread(target=_serve, args=(args, service, session, ManualClock(500.0),
                                                   stop, time.perf_counter(), link_start_up),
                              daemon=True)
    server.start()
    try:
        wait_for(lambda: asker.ident is not None and not asker.is_alive(), 30.0,
                 "the client's requests to be answered")
        assert sync.interests == list(WANTED)  # the declaration reached the link
        assert [v.peer for v in replies["liveness"]] == ["sauv1"]  # a linked vehicle's view
    finally:
        stop.set()
        server.join(10.0)
        client.close()
        session.close()
