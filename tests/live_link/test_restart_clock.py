# Rule: a server restarted on its data dir without --mission-start (a supervisor that lost
# the option, an operator at sea) must continue mission time. On the previous main its
# clock restarted at 0: its new writes hid behind its pre-crash values and its peers
# dropped its packets as stale. Real processes on 127.0.0.1; waits have deadlines.
"""Mission time survives a restart: writes stay newest, peers keep taking the packets."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import pytest

from tests.helpers.waiting import wait_for
from tests.live_link.conftest import Proc
from wm_client.model import NewValue

pytestmark = pytest.mark.live

SCALE = 100.0  # 3 wall seconds are 300 mission seconds: past the sync core's stale limit
PAIR = ("sauv1", "iauv1")


def _server(tmp: Path, vehicle: str, endpoint: str, key: Path, *clock: str) -> Proc:
    return Proc(f"{vehicle}-{time.monotonic_ns()}", tmp, "server", "--vehicle", vehicle,
                "--data-dir", str(tmp / vehicle), "--listen", endpoint, "--link",
                "--team", ",".join(PAIR), "--team-key-file", str(key), "--interest", "*",
                *clock)


def _client(endpoint: str, vehicle: str):  # -> ZenohClient, once the server answers
    from wm_client.api import WorldModelError
    from wm_client.client import ZenohClient

    holder: list[ZenohClient] = []

    def up() -> bool:
        try:
            client = ZenohClient(endpoint, vehicle, timeout_s=2.0)
            client.stats()
        except WorldModelError:
            return False
        holder.append(client)
        return True

    wait_for(up, 30.0, f"{vehicle} to answer")
    return holder[0]


def close_pair(clients: dict[str, Any], proxy: Proc, servers: dict[str, Proc]) -> None:
    """Close the clients, then stop the proxy and the servers."""
    for c in clients.values():
        c.close()
    proxy.stop()
    for s in servers.values():
        s.stop()


def test_a_restart_without_mission_start_continues_mission_time(tmp_path: Path,
                                                                free_port) -> None:
    key = tmp_path / "team.key"
    key.write_text(os.urandom(16).hex())
    ends = {v: f"tcp/127.0.0.1:{free_port()}" for v in PAIR}
    start = time.time() - 20.0  # mission time is already ~2000 s
    clock = ("--mission-start", str(start), "--time-scale", str(SCALE))
    servers = {v: _server(tmp_path, v, ends[v], key, *clock) for v in PAIR}
    islands = [a for v in PAIR for a in ("--island", f"{v}={ends[v]}")]
    proxy = Proc("proxy", tmp_path, "proxy", *islands, "--time-scale", str(SCALE), "--seed", "1")
    clients = {v: _client(ends[v], v) for v in PAIR}
    try:
        sauv1, iauv1 = clients["sauv1"], clients["iauv1"]
        now_s = sauv1.stats()["now_s"]
        sauv1.assert_values([NewValue("target/1", "type", "Target", now_s),
                             NewValue("target/1", "name", "before", now_s)])
        wait_for(lambda: iauv1.latest("target/1", "name") is not None, 30.0,
                 "the first write to cross the link")
        stored = json.loads((tmp_path / "sauv1" / "mission.json").read_text())
        assert stored == {"mission_start_epoch_s": start, "time_scale": SCALE}

        sauv1.close()
        assert servers["sauv1"].stop() == 0
        time.sleep(0.5)  # a real outage: the peer's clock runs on
        servers["sauv1"] = _server(tmp_path, "sauv1", ends["sauv1"], key)  # no clock options
        sauv1 = clients["sauv1"] = _client(ends["sauv1"], "sauv1")
        restarted_s = sauv1.stats()["now_s"]
        assert abs(restarted_s - iauv1.stats()["now_s"]) < 0.05 * SCALE
        sauv1.assert_raw([["target/1", "name", "after", None]])
        latest = sauv1.latest("target/1", "name")
        assert latest is not None and latest.value == "after"
        wait_for(lambda: (pv := iauv1.latest("target/1", "name")) is not None
                 and pv.value == "after", 30.0, "the restarted server's write to reach its peer")
        dropped = iauv1.stats()["sync"]["dropped"]
        assert dropped.get("stale", 0) == 0, dropped
    finally:
        close_pair(clients, proxy, servers)
