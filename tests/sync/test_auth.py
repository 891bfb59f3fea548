# Rule: the team key loader accepts hex or raw files of at least 16 bytes and explains
# every refusal; tags are deterministic truncated HMACs.
"""Tests of team key loading and packet sealing."""

from __future__ import annotations

import pytest

from wm_server.sync.auth import TAG_BYTES, TeamKeyError, load_team_key, open_sealed, seal


def test_hex_key_file(tmp_path):
    path = tmp_path / "team.key"
    path.write_text("00112233445566778899aabbccddeeff\n0011\n")
    assert load_team_key(path) == bytes.fromhex("00112233445566778899aabbccddeeff0011")


def test_raw_key_file(tmp_path):
    path = tmp_path / "team.key"
    raw = bytes(range(200, 220))
    path.write_bytes(raw)
    assert load_team_key(path) == raw


def test_short_key_is_refused(tmp_path):
    path = tmp_path / "team.key"
    path.write_text("00112233")
    with pytest.raises(TeamKeyError, match="4 bytes; at least 16"):
        load_team_key(path)


def test_missing_key_file_is_refused(tmp_path):
    with pytest.raises(TeamKeyError, match="cannot read team key file"):
        load_team_key(tmp_path / "nope.key")


def test_seal_and_open():
    key = b"k" * 16
    packet = seal(key, b"hello")
    assert len(packet) == 5 + TAG_BYTES
    assert open_sealed(key, packet) == b"hello"
    assert open_sealed(b"j" * 16, packet) is None
    assert open_sealed(key, packet[:TAG_BYTES]) is None
