# Rule: a server killed -9 and restarted on its data dir asks its peers for what its
# clients declared before the crash, even when no client declares again. On the previous
# main it asked for nothing (interests lived only in the process, and a client's
# re-declaration could land before the link was wired and vanish): its peers sent it
# nothing more, and a live mission stalled for good with that vehicle deaf (the
# kill -9 fault test timed out). Real processes on 127.0.0.1; waits have deadlines.
"""A restarted server's interests come back from its data directory."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest

from tests.helpers.waiting import wait_for
from tests.live_link.conftest import Proc
from tests.live_link.test_restart_clock import _client, close_pair
from wm_client.interest import Interest
from wm_client.model import NewValue

pytestmark = pytest.mark.live

SCALE = 20.0
PAIR = ("sauv1", "iauv1")


def _server(tmp: Path, vehicle: str, endpoint: str, key: Path, start: float,
            *interest: str) -> Proc:
    return Proc(f"{vehicle}-{time.monotonic_ns()}", tmp, "server", "--vehicle", vehicle,
                "--data-dir", str(tmp / vehicle), "--listen", endpoint, "--link",
                "--team", ",".join(PAIR), "--team-key-file", str(key),
                "--mission-start", str(start), "--time-scale", str(SCALE), *interest)


def test_a_server_killed_and_restarted_still_asks_for_what_its_clients_declared(
        tmp_path: Path, free_port) -> None:
    key = tmp_path / "team.key"
    key.write_text(os.urandom(16).hex())
    ends = {v: f"tcp/127.0.0.1:{free_port()}" for v in PAIR}
    start = time.time()
    servers = {"sauv1": _server(tmp_path, "sauv1", ends["sauv1"], key, start, "--interest", "*"),
               # iauv1 asks only for what its client declares, as a compose team's servers
               "iauv1": _server(tmp_path, "iauv1", ends["iauv1"], key, start)}
    islands = [a for v in PAIR for a in ("--island", f"{v}={ends[v]}")]
    proxy = Proc("proxy", tmp_path, "proxy", *islands, "--time-scale", str(SCALE), "--seed", "1")
    clients = {v: _client(ends[v], v) for v in PAIR}
    try:
        sauv1, iauv1 = clients["sauv1"], clients["iauv1"]
        iauv1.declare_interest([Interest("Target")])
        now_s = sauv1.stats()["now_s"]
        sauv1.assert_values([NewValue("target/1", "type", "Target", now_s),
                             NewValue("target/1", "name", "before", now_s)])
        wait_for(lambda: iauv1.latest("target/1", "name") is not None, 30.0,
                 "the first write to reach iauv1")

        iauv1.close()
        servers["iauv1"].proc.send_signal(signal.SIGKILL)
        servers["iauv1"].stop()
        servers["iauv1"] = _server(tmp_path, "iauv1", ends["iauv1"], key, start)
        iauv1 = clients["iauv1"] = _client(ends["iauv1"], "iauv1")  # declares nothing
        assert "interests_restored" in servers["iauv1"].log()
        now_s = sauv1.stats()["now_s"]
        sauv1.assert_values([NewValue("target/1", "name", "after", now_s)])
        wait_for(lambda: (pv := iauv1.latest("target/1", "name")) is not None
                 and pv.value == "after", 30.0,
                 "a write made after the restart to reach the restarted server")
    finally:
        close_pair(clients, proxy, servers)
