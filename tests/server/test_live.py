# Rule: live tests. Each starts real `auvwm server` processes on 127.0.0.1 (free port,
# temp data dir) and talks to them with ZenohClient; waits are conditions with deadlines.
"""The daemon over Zenoh: every op, subscriptions, bad requests, unreachable, restart."""

from __future__ import annotations

import argparse
import json
import signal
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from wm_client import wire
from wm_client.api import RequestRejected, ServerUnreachable
from wm_client.client import ZenohClient
from wm_client.interest import Interest
from wm_client.model import EntityRef, NewValue, PropertyValue
from wm_client.transport import Session
from wm_server.store.background_cpus import allowed_cpus

from .conftest import LiveServer

pytestmark = pytest.mark.live


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    from tests.conftest import _free_port

    data = tmp_path_factory.mktemp("live") / "data"
    live = LiveServer("sauv1", data, _free_port(), "--time-scale", "10")
    try:
        live.wait_ready()
        yield live
    finally:
        live.kill()


@pytest.fixture
def client(server: LiveServer) -> Iterator[ZenohClient]:
    with ZenohClient(server.endpoint, server.vehicle, timeout_s=5.0) as c:
        yield c


def test_assert_latest_history_entities_sparql_stats(client: ZenohClient) -> None:
    stored = client.assert_values([
        NewValue("vehicle/iauv1", "type", "InspectionAUV", 0.0),
        NewValue("vehicle/iauv1", "position", (0, 0, 10), 1.0),
        NewValue("vehicle/iauv1", "position", (5, 0, 10), 2.0),
        NewValue("task/3", "type", "InspectionTask", 2.0),
        NewValue("task/3", "assignee", EntityRef("vehicle/iauv1"), 2.5),
        NewValue("task/3", "target", EntityRef("target/3"), 2.5),
    ])
    assert [pv.source for pv in stored] == ["sauv1"] * 6
    assert [pv.seq for pv in stored] == list(range(stored[0].seq, stored[0].seq + 6))
    latest = client.latest("vehicle/iauv1", "position")
    assert latest is not None and latest.value == (5.0, 0.0, 10.0)
    assert client.latest("task/3", "assignee") == stored[4]
    assert [pv.timestamp_s for pv in client.history("vehicle/iauv1", "position")] == [1.0, 2.0]
    assert client.history("vehicle/iauv1", "position", 1.5, None) == [stored[2]]
    vehicles = {s.entity: s for s in client.entities("Vehicle")}
    assert vehicles["vehicle/iauv1"].cls == "InspectionAUV"
    assert vehicles["vehicle/iauv1"].latest["position"] == stored[2]
    assert [s.entity for s in client.entities("Task")] == ["task/3"]
    rows = client.sparql("SELECT ?a ?pv WHERE { ?a ont:latestValue ?pv }")
    assert len(rows) >= 4 and all(set(row) == {"a", "pv"} for row in rows)
    stats = client.stats()
    assert stats["vehicle"] == "sauv1" and stats["values_stored"] >= 5
    assert stats["entities_by_class"]["InspectionAUV"] >= 1
    assert stats["store_bytes"] > 0
    allowed = sorted(allowed_cpus())  # the default --background-cpus auto
    assert stats["background"]["cpus"] == (allowed[1:] if len(allowed) >= 2 else None)
    client.declare_interest([Interest("Target", ("classification",))])


def test_server_defaults_timestamps_to_mission_time(client: ZenohClient) -> None:
    # the module's server is shared between workers' tests: type the entity here
    pv = client.assert_raw([["vehicle/iauv1", "type", "InspectionAUV", 0.0],
                            ["vehicle/iauv1", "status", "transit", None]])[1]
    now_s = client.stats()["now_s"]
    assert 0.0 < pv.timestamp_s <= now_s


def test_subscribe_by_class_prop_and_entity(client: ZenohClient) -> None:
    client.assert_values([NewValue("target/1", "type", "Target", 1.0),
                          NewValue("vehicle/sauv1", "type", "SearchAUV", 1.0)])
    got: list[PropertyValue] = []
    done = threading.Event()

    def on_change(pv: PropertyValue) -> None:
        got.append(pv)
        client.latest(pv.entity, pv.prop)  # callbacks may use the client
        if len(got) == 2:
            done.set()

    by_class = client.subscribe(on_change, cls="Vehicle")
    by_entity = client.subscribe(entity="target/1")
    by_prop = client.subscribe(prop="classification")
    client.assert_values([
        NewValue("target/1", "classification", "artefact", 9.0),
        NewValue("vehicle/sauv1", "position", (1, 1, 1), 9.0),
        NewValue("vehicle/sauv1", "status", "search", 9.0),
    ])
    assert done.wait(5.0)
    assert [pv.prop for pv in got] == ["position", "status"]
    first = by_entity.get(5.0)
    assert first is not None and (first.entity, first.prop) == ("target/1", "classification")
    classified = by_prop.get(5.0)
    assert classified is not None and classified.value == "artefact"
    assert by_entity.get(0.2) is None
    by_class.cancel()
    by_entity.cancel()
    assert list(by_entity) == []  # a cancelled stream ends
    by_prop.cancel()


def test_bad_requests_over_the_wire_and_server_keeps_serving(
    server: LiveServer, client: ZenohClient
) -> None:
    # the module's server is shared: do not rely on another test having typed target/1
    client.assert_values([NewValue("target/1", "type", "Target", 0.5)])
    before = client.stats()["values_stored"]
    with pytest.raises(RequestRejected, match="unknown property 'colour'") as info:
        client.latest("target/1", "colour")
    assert info.value.code == "bad_request"
    with pytest.raises(RequestRejected, match=r"values\[1\].*finite"):
        client.assert_values([NewValue("target/1", "name", "a", 1.0),
                              NewValue("target/1", "name", "b", float("nan"))])
    with pytest.raises(RequestRejected, match="updates are not allowed"):
        client.sparql("INSERT DATA { <urn:a> <urn:b> <urn:c> }")
    with pytest.raises(RequestRejected, match="syntax error"):
        client.sparql("SELECT WHERE")
    with pytest.raises(RequestRejected, match="unknown class"):
        client.entities("Wreck")
    with Session.open(mode="client", connect=[server.endpoint]) as raw:
        for payload in (b"\xc1\xc1", b"\x00" * 3, wire.pack([1, 2, 3])):
            result = raw.query("auvwm/sauv1/wm/assert", payload, 5.0)
            reply = wire.unpack(result.replies[0])
            assert reply["ok"] is False and reply["error"]["code"] == "bad_request"
    stats = client.stats()
    assert stats["values_stored"] == before
    assert stats["errors_by_code"]["bad_request"] >= 8
    assert server.proc.poll() is None
    assert client.assert_values([NewValue("target/1", "name", "ok", 2.0)])[0].value == "ok"


def test_unreachable_endpoint_and_wrong_vehicle(server: LiveServer,
                                                free_port: Callable[[], int]) -> None:
    started = time.monotonic()
    with pytest.raises(ServerUnreachable):
        ZenohClient(f"tcp/127.0.0.1:{free_port()}", "sauv1")
    with ZenohClient(server.endpoint, "iauv9") as other, pytest.raises(ServerUnreachable):
        other.stats()
    assert time.monotonic() - started < 3.0


def test_query_cli_prints_json(server: LiveServer, capsys: pytest.CaptureFixture[str]) -> None:
    from auvwm.commands import query

    def cli(*args: str) -> tuple[int, str, str]:
        parser = argparse.ArgumentParser()
        query.add_arguments(parser)
        code = query.run(parser.parse_args(
            ["--connect", server.endpoint, "--vehicle", "sauv1", *args]))
        out, err = capsys.readouterr()
        return code, out, err

    code, _, err = cli("assert", "mission/main", "type", "Mission")
    assert code == 0, err
    assert cli("assert", "mission/main", "missionState", "running")[0] == 0
    code, out, _ = cli("latest", "mission/main", "missionState")
    assert code == 0 and json.loads(out)["value"] == "running"
    code, _, err = cli("latest", "mission/main", "colour")
    assert code == 1 and "unknown property" in json.loads(err)["error"]["message"]
    assert json.loads(cli("stats")[1])["vehicle"] == "sauv1"
    code, out, _ = cli("backlog")  # a server without a link owes nobody anything
    assert code == 0 and json.loads(out) == {"busy": False, "high_water_values": None,
                                             "drain_s": None, "peers": []}
    code, _, err = cli("--timeout-s", "1", "history", "mission/main", "missionState",
                       "--start", "nan")
    assert code == 1 and "finite" in err


def test_sigterm_exits_cleanly_and_restart_keeps_data(
    start_server: Callable[..., LiveServer], tmp_path: Path
) -> None:
    first = start_server("iauv1", tmp_path / "restart")
    with ZenohClient(first.endpoint, "iauv1") as c:
        stored = c.assert_values([NewValue("target/4", "type", "Target", 1.0),
                                  NewValue("target/4", "targetPosition", (4, 4, 4), 1.0)])
    assert first.terminate() == 0
    log = [json.loads(line) for line in first.log().splitlines() if line.startswith("{")]
    assert any(entry["event"] == "store_closed" for entry in log)
    second = start_server("iauv1", tmp_path / "restart")
    with ZenohClient(second.endpoint, "iauv1") as c:
        assert c.latest("target/4", "targetPosition") == stored[1]
        assert c.assert_values([NewValue("target/4", "name", "n", 2.0)])[0].seq == 3
    second.proc.send_signal(signal.SIGINT)
    assert second.proc.wait(10) == 0


def test_second_server_on_same_port_or_store_fails_clearly(
    server: LiveServer, tmp_path: Path
) -> None:
    from tests.conftest import _free_port

    same_port = LiveServer("sauv2", tmp_path / "other", int(server.endpoint.rsplit(":", 1)[1]))
    same_store = LiveServer("sauv1", server.data_dir, _free_port())
    assert same_port.proc.wait(60) == 1
    assert '"event": "listen_failed"' in same_port.log()
    assert same_store.proc.wait(60) == 1
    assert '"event": "store_unavailable"' in same_store.log()
    assert "is a server for it still running?" in same_store.log()
    same_port.kill()
    same_store.kill()
    with ZenohClient(server.endpoint, "sauv1") as c:
        assert c.stats()["vehicle"] == "sauv1"
