# Rule: fixtures of the server tests. Live servers run as real `auvwm server` processes on
# 127.0.0.1 with a free port and a temp data dir; waits poll a condition with a deadline.
"""Fixtures: an in-memory service on a manual clock, a recording sync core, live daemons."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest

from tests.helpers.waiting import wait_for
from wm_client.api import LinkBacklog
from wm_client.clock import ManualClock
from wm_client.interest import Interest
from wm_client.model import PropertyValue
from wm_server.service import WorldModelService
from wm_server.store.memory import MemoryStore

REPO = Path(__file__).resolve().parents[2]


class RecordingSync:
    """A LinkSync test double: records calls; receive_packet decodes a tiny test format."""

    def __init__(self, vehicle: str = "sauv1") -> None:
        self._vehicle = vehicle
        self.stored: list[PropertyValue] = []
        self.interests: list[Interest] = []
        self.packets: list[bytes] = []
        self.inbox: dict[bytes, list[PropertyValue]] = {}
        self.outbox: list[bytes] = []
        self.fail_on_receive = False
        self.backlog_now = LinkBacklog()

    @property
    def vehicle(self) -> str:
        return self._vehicle

    def on_stored(self, values: Sequence[PropertyValue], now_s: float) -> None:
        self.stored.extend(values)

    def set_local_interests(self, interests: Sequence[Interest], now_s: float) -> None:
        self.interests = list(interests)

    def receive_packet(self, data: bytes, now_s: float) -> list[PropertyValue]:
        self.packets.append(data)
        if self.fail_on_receive:
            raise RuntimeError("sync core bug")
        return list(self.inbox.get(data, []))

    def packet_to_send(self, now_s: float, max_bytes: int) -> bytes | None:
        return self.outbox.pop(0)[:max_bytes] if self.outbox else None

    def next_timer_s(self) -> float | None:
        return None

    def peers_heard(self) -> dict[str, float]:
        return {"iauv1": 3.0}

    def stats(self) -> dict[str, Any]:
        return {"packets_received": len(self.packets)}

    def backlog(self, now_s: float) -> LinkBacklog:
        return self.backlog_now

    def fits_packet(self, value: PropertyValue, entity_class: str | None,
                    max_bytes: int) -> bool:
        return len(repr(value.value)) < max_bytes




@pytest.fixture
def clock() -> ManualClock:
    return ManualClock(100.0)


@pytest.fixture
def service(clock: ManualClock) -> WorldModelService:
    return WorldModelService("sauv1", MemoryStore(), clock=clock)




class LiveServer:
    """An `auvwm server` subprocess."""

    def __init__(self, vehicle: str, data_dir: Path, port: int, *extra: str) -> None:
        self.vehicle = vehicle
        self.data_dir = data_dir
        self.endpoint = f"tcp/127.0.0.1:{port}"
        self.log_path = data_dir.parent / f"{data_dir.name}-{port}.log"
        self._log = self.log_path.open("wb")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "auvwm.cli", "server", "--vehicle", vehicle,
             "--data-dir", str(data_dir), "--listen", self.endpoint, *extra],
            cwd=REPO, stdout=subprocess.DEVNULL, stderr=self._log,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )

    def wait_ready(self, timeout_s: float = 20.0, credentials: Path | None = None) -> None:
        from wm_client.api import WorldModelError
        from wm_client.client import ZenohClient

        def answers() -> bool:
            if self.proc.poll() is not None:
                raise AssertionError(f"server exited early:\n{self.log()}")
            try:
                with ZenohClient(self.endpoint, self.vehicle, timeout_s=1.0,
                                 credentials=credentials) as client:
                    client.stats()
                return True
            except WorldModelError:
                return False

        wait_for(answers, timeout_s, "the server to answer stats")

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")

    def terminate(self, timeout_s: float = 10.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            return self.proc.wait(timeout_s)
        finally:
            self._log.close()

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)
        self._log.close()


def linked_server(tmp: Path, *extra: str) -> Iterator[LiveServer]:
    """A module fixture's body: sauv1's server with a link to a two-vehicle team (a fresh
    team key under ``tmp``), at time scale 20, ready; killed afterwards."""
    from tests.conftest import _free_port

    key = tmp / "team.key"
    key.write_text(os.urandom(16).hex())
    live = LiveServer("sauv1", tmp / "data", _free_port(), "--time-scale", "20", "--link",
                      "--team", "sauv1,iauv1", "--team-key-file", str(key), *extra)
    try:
        live.wait_ready()
        yield live
    finally:
        live.kill()


@pytest.fixture
def start_server(tmp_path: Path, free_port: Callable[[], int]) -> Iterator[
        Callable[..., LiveServer]]:
    servers: list[LiveServer] = []

    def start(vehicle: str = "sauv1", data_dir: Path | None = None, *extra: str) -> LiveServer:
        server = LiveServer(vehicle, data_dir or tmp_path / "data", free_port(), *extra)
        servers.append(server)
        server.wait_ready()
        return server

    yield start
    for server in servers:
        server.kill()
