# Rule: what a vehicle's server asks its peers for is never lost, written as attacks: a
# client declaring in the instant before the link is wired (a restarted server answered
# requests before its sync core was attached, and the declaration vanished), and a
# server killed and restarted whose clients never notice (its stored interests must
# come back). Peers send a server nothing it has not asked for, so either loss left a
# live team's vehicle deaf for the rest of the mission.
"""Interests survive an early declaration and a restart; the interest file is checked."""

from __future__ import annotations

from pathlib import Path

import pytest

from wm_client.clock import ManualClock
from wm_client.interest import Interest
from wm_server.interest_file import (
    INTERESTS_FILE,
    InterestFileError,
    read_interests,
    write_interests,
)
from wm_server.service import WorldModelService
from wm_server.store.memory import MemoryStore

from .conftest import RecordingSync

INSPECTION = (Interest("Task", ("assignee", "vote")), Interest("Target", (), "target/*"),
              Interest())


def test_interests_declared_before_the_link_is_wired_reach_the_sync_core() -> None:
    service = WorldModelService("iauv1", MemoryStore(), clock=ManualClock(500.0))
    service.declare_interest(INSPECTION)  # a client's re-declaration, racing the start-up
    sync = RecordingSync("iauv1")
    service.attach_sync(sync)
    assert sync.interests == list(INSPECTION)
    assert service.interests == INSPECTION


def test_every_declaration_is_told_to_the_keeper_last_one_kept() -> None:
    service = WorldModelService("iauv1", MemoryStore(), clock=ManualClock(0.0))
    kept: list[tuple[Interest, ...]] = []
    service.on_interests = kept.append
    service.declare_interest(INSPECTION)
    service.declare_interest(INSPECTION[:1])
    assert kept == [INSPECTION, INSPECTION[:1]] and service.interests == INSPECTION[:1]
    with pytest.raises(Exception, match="at most"):
        service.declare_interest([Interest()] * 33)  # refused: neither kept nor changed
    assert len(kept) == 2 and service.interests == INSPECTION[:1]


def test_stored_interests_read_back_as_declared(tmp_path: Path) -> None:
    assert read_interests(tmp_path) is None  # a fresh data directory: nothing declared
    write_interests(tmp_path, INSPECTION)
    assert read_interests(tmp_path) == INSPECTION
    write_interests(tmp_path, ())
    assert read_interests(tmp_path) == ()
    assert not (tmp_path / "interests.tmp").exists()  # replaced atomically


@pytest.mark.parametrize("text", [
    "{not json", '{"interests": 3}', '{"interests": [{"cls": "Spaceship"}]}',
    '{"interests": [{"cls": "Task", "props": ["colour"]}]}', '{"other": []}',
])
def test_a_damaged_interest_file_is_refused_naming_the_file(tmp_path: Path, text: str) -> None:
    (tmp_path / INTERESTS_FILE).write_text(text)
    with pytest.raises(InterestFileError, match=INTERESTS_FILE):
        read_interests(tmp_path)
