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


def test_saving_the_interests_holds_up_neither_asserts_nor_the_link() -> None:
    # The file is fsynced: a client flooding `interest` requests made every assert and
    # every link packet wait on the disk while the service lock was held.
    import threading

    from wm_client.model import NewValue

    service = WorldModelService("iauv1", MemoryStore(), clock=ManualClock(500.0))
    service.attach_sync(RecordingSync("iauv1"))
    in_save, release = threading.Event(), threading.Event()
    saves: list[tuple[Interest, ...]] = []

    def slow_disk(interests: tuple[Interest, ...]) -> None:
        in_save.set()
        assert release.wait(10.0)
        saves.append(interests)

    service.on_interests = slow_disk
    declaring = threading.Thread(target=service.declare_interest, args=(INSPECTION,))
    declaring.start()
    try:
        assert in_save.wait(10.0)
        done = threading.Event()

        def write() -> None:
            service.assert_values([NewValue("vehicle/iauv1", "type", "InspectionAUV", 1.0)])
            service.link_packet(501.0, 512)
            done.set()

        threading.Thread(target=write).start()
        assert done.wait(10.0), "an assert waited for the interest file"
    finally:
        release.set()
        declaring.join(10.0)
    assert saves == [INSPECTION]


def test_only_the_newest_declaration_is_saved_when_two_race() -> None:
    import threading

    service = WorldModelService("iauv1", MemoryStore(), clock=ManualClock(500.0))
    first_in, release = threading.Event(), threading.Event()
    saves: list[tuple[Interest, ...]] = []

    def disk(interests: tuple[Interest, ...]) -> None:
        if not saves and not first_in.is_set():
            first_in.set()
            assert release.wait(10.0)
        saves.append(interests)

    service.on_interests = disk
    first = threading.Thread(target=service.declare_interest, args=(INSPECTION[:1],))
    first.start()
    assert first_in.wait(10.0)
    second = threading.Thread(target=service.declare_interest, args=(INSPECTION,))
    second.start()
    release.set()
    first.join(10.0)
    second.join(10.0)
    assert saves[-1] == INSPECTION  # the file ends with the newest declaration
    assert service.interests == INSPECTION
