# Rule: the write-ahead log gives back exactly the records whose append returned, cuts a
# torn or corrupt tail off (and keeps appending after it), and forgets what a checkpoint
# says is indexed.
"""Tests of wm_server.store.wal."""

from __future__ import annotations

import pathlib

import pytest

from tests.store.test_contract import ROUND_TRIP_VALUES
from wm_client.model import EntityRef, PropertyValue
from wm_server.store.wal import Position, WriteAheadLog, decode_payload, encode_batch


def values(first: int, n: int = 3) -> list[PropertyValue]:
    return [PropertyValue(f"target/{i}", "position", (float(i), -0.0, 1e300), i * 0.5,
                          "sauv1", i) for i in range(first, first + n)]


def opened(path: pathlib.Path, segment_bytes: int = 1 << 20) -> WriteAheadLog:
    log = WriteAheadLog(path, segment_bytes)
    log.replay()
    return log


def test_every_value_type_round_trips_exactly() -> None:
    written = [PropertyValue("target/9", "name", v, float(i), "sauv1", i + 1)
               for i, v in enumerate(ROUND_TRIP_VALUES)]
    written.append(PropertyValue("odd id/ü", "p#q", EntityRef("target/x"), -1.5, "ü v", 2**70))
    record = encode_batch(written)
    got = decode_payload(record[12:])
    assert got == written
    for a, b in zip(got, written, strict=True):
        assert type(a.value) is type(b.value)
        assert repr(a.value) == repr(b.value)


def test_a_bad_value_is_refused_before_anything_is_written() -> None:
    with pytest.raises(TypeError, match="cannot store"):
        encode_batch([PropertyValue("target/1", "name", [1, 2], 0.0, "sauv1", 1)])  # type: ignore[arg-type]


def test_replay_returns_the_records_after_the_checkpoint(tmp_path: pathlib.Path) -> None:
    log = opened(tmp_path)
    ends = [log.append(encode_batch(values(i * 3))) for i in range(4)]
    assert ends == sorted(ends) and log.end() == ends[-1]
    log.checkpoint(ends[1])
    log.close()
    again = WriteAheadLog(tmp_path)
    records = again.replay()
    assert [r.values for r in records] == [values(6), values(9)]
    assert [r.end for r in records] == ends[2:]
    assert again.torn_bytes == 0
    again.close()


def test_a_torn_tail_is_cut_off_and_appends_continue(tmp_path: pathlib.Path) -> None:
    log = opened(tmp_path)
    log.append(encode_batch(values(0)))
    record = encode_batch(values(3))
    segment = next(tmp_path.glob("*.wal"))
    with open(segment, "ab") as handle:  # a write the kill interrupted
        handle.write(record[: len(record) // 2])
    log.close()
    again = WriteAheadLog(tmp_path)
    assert [r.values for r in again.replay()] == [values(0)]
    assert again.torn_bytes == len(record) // 2
    again.append(encode_batch(values(6)))
    again.close()
    third = WriteAheadLog(tmp_path)
    assert [r.values for r in third.replay()] == [values(0), values(6)]
    third.close()


def test_a_corrupt_record_ends_the_log(tmp_path: pathlib.Path) -> None:
    log = opened(tmp_path)
    log.append(encode_batch(values(0)))
    end = log.append(encode_batch(values(3)))
    log.append(encode_batch(values(6)))
    log.close()
    segment = next(tmp_path.glob("*.wal"))
    data = bytearray(segment.read_bytes())
    data[end.offset - 1] ^= 0xFF  # flip a payload byte of the second record
    segment.write_bytes(bytes(data))
    again = WriteAheadLog(tmp_path)
    assert [r.values for r in again.replay()] == [values(0)]
    assert again.torn_bytes > 0
    again.close()


def test_segments_rotate_and_indexed_ones_are_deleted(tmp_path: pathlib.Path) -> None:
    log = opened(tmp_path, segment_bytes=200)
    ends = [log.append(encode_batch(values(i * 3))) for i in range(6)]
    assert len({e.segment for e in ends}) > 2
    assert log.size_bytes() > 0
    log.checkpoint(ends[3])
    remaining = sorted(int(p.stem) for p in tmp_path.glob("*.wal"))
    assert remaining[0] == ends[3].segment
    log.close()
    again = WriteAheadLog(tmp_path, segment_bytes=200)
    assert [r.values for r in again.replay()] == [values(12), values(15)]
    again.close()


def test_an_unreadable_checkpoint_replays_everything(tmp_path: pathlib.Path) -> None:
    log = opened(tmp_path)
    end = log.append(encode_batch(values(0)))
    log.checkpoint(end)
    log.close()
    (tmp_path / "checkpoint").write_text("garbage")
    again = WriteAheadLog(tmp_path)
    assert again.read_checkpoint() == Position(-1, 0)
    assert [r.values for r in again.replay()] == [values(0)]
    again.close()


def test_append_needs_an_open_log(tmp_path: pathlib.Path) -> None:
    log = WriteAheadLog(tmp_path)
    with pytest.raises(RuntimeError, match="closed"):
        log.append(encode_batch(values(0)))
