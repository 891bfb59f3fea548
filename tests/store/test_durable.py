# Rule: what only the durable store promises: surviving kill -9 with no acked write lost
# and no partial PropertyValue, and resolving links left by a crash between commit and
# clean-up when it reopens.
"""Durable-store tests: kill -9 trials and crash-leftover recovery."""

from __future__ import annotations

import pathlib
import random

from pyoxigraph import Literal, Store

from tests.store.crash_writer import batch, check_store, run_trial
from wm_client.model import PropertyValue
from wm_server.store import DurableStore, open_store
from wm_server.store import rdf_mapping as rdf


def test_kill_minus_nine_loses_no_acked_write(tmp_path: pathlib.Path) -> None:
    rng = random.Random(20261213)
    for trial in range(3):
        data_dir = tmp_path / f"trial{trial}"
        result = run_trial(data_dir, rng, max_acks=15)
        assert result.acked_batches >= 1
        assert result.lost_acked == 0
        assert result.partial_nodes == 0
        assert result.wrong_latest == 0
        assert result.stored_values >= result.acked_batches * len(batch(0))


def test_reopen_resolves_links_left_by_a_crash(tmp_path: pathlib.Path) -> None:
    store = DurableStore(tmp_path)
    old = PropertyValue("vehicle/iauv1", "position", (1.0, 1.0, 1.0), 1.0, "iauv1", 1)
    new = PropertyValue("vehicle/iauv1", "position", (2.0, 2.0, 2.0), 2.0, "iauv1", 2)
    store.add([old])
    store.add([new])
    store.close()
    # A crash after the commit and before the clean-up leaves the superseded records.
    raw = Store(str(tmp_path / "rdf"))
    raw.extend([rdf.latest_quad(old), rdf.max_seq_quad("iauv1", 1)])
    del raw
    store = DurableStore(tmp_path)
    assert store.latest("vehicle/iauv1", "position") == new
    assert store.max_seq("iauv1") == 2
    links = store.sparql("SELECT ?pv WHERE { ?a ont:latestValue ?pv }")
    assert links == [{"pv": "https://w3id.org/auvwm/id/pv/iauv1/2"}]
    store.close()
    raw = Store(str(tmp_path / "rdf"))
    seqs = list(raw.quads_for_pattern(None, rdf.MAX_SEQUENCE, None, rdf.META_GRAPH))
    del raw
    assert len(seqs) == 1
    assert isinstance(seqs[0].object, Literal) and seqs[0].object.value == "2"


def test_open_store_picks_the_backend(tmp_path: pathlib.Path) -> None:
    memory = open_store(None)
    durable = open_store(tmp_path / "d")
    try:
        assert memory.size_bytes() == 0
        assert isinstance(durable, DurableStore)
        assert (tmp_path / "d" / "rdf").is_dir()
    finally:
        memory.close()
        durable.close()


def test_the_crash_checker_sees_partial_nodes_and_lost_writes(tmp_path: pathlib.Path) -> None:
    store = DurableStore(tmp_path)
    store.add(batch(0))
    store.close()
    # Half a PropertyValue, as a one-transaction-per-triple store leaves after a crash.
    raw = Store(str(tmp_path / "rdf"))
    raw.extend(rdf.pv_quads(batch(5)[0])[:3])
    del raw
    result = check_store(tmp_path, [0, 1], running=True)
    assert result.partial_nodes == 1
    assert result.lost_acked == len(batch(1))
