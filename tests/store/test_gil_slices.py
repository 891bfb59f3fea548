# Rule: the indexer's line reader hands pyoxigraph exactly the lines it was given (in some
# order), in bounded pieces, and frees them as it goes; lists are freed in slices.
"""Tests of wm_server.store.gil_slices."""

from __future__ import annotations

import io
from typing import Literal

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pyoxigraph import RdfFormat, Store

from wm_client.model import PropertyValue
from wm_server.store import rdf_text
from wm_server.store.gil_slices import LineStream, free_in_slices, line_reader


def read_all(stream: io.RawIOBase, buffer_bytes: int) -> bytes:
    out = bytearray()
    buffer = bytearray(buffer_bytes)
    while n := stream.readinto(buffer):
        out += buffer[:n]
    return bytes(out)


SURROGATES: tuple[Literal["Cs"]] = ("Cs",)  # not encodable as UTF-8
LINE = st.text(st.characters(blacklist_characters="\n", blacklist_categories=SURROGATES),
               max_size=30).map(lambda s: s + "\n")


@given(st.lists(LINE, max_size=60),
       st.integers(1, 7), st.integers(1, 50))
def test_every_line_comes_out_once_whatever_the_piece_and_buffer_sizes(
        lines: list[str], per_piece: int, buffer_bytes: int) -> None:
    expected = sorted(lines)
    stream = LineStream(list(lines), lines_per_piece=per_piece)
    data = read_all(stream, buffer_bytes).decode()
    assert sorted(line + "\n" for line in data.split("\n")[:-1]) == expected


def test_the_list_is_consumed_piece_by_piece() -> None:
    lines = [f"line {i}\n" for i in range(10)]
    stream = LineStream(lines, lines_per_piece=4)
    stream.readinto(bytearray(1))  # the first piece is taken from the end of the list
    assert lines == [f"line {i}\n" for i in range(6)]
    read_all(stream, 100)
    assert lines == []


def test_an_empty_list_reads_as_the_end_at_once() -> None:
    assert line_reader([]).read() == b""


def test_a_piece_size_below_one_is_refused() -> None:
    with pytest.raises(ValueError, match="lines_per_piece"):
        LineStream(["a\n"], lines_per_piece=0)


def test_bulk_load_from_the_reader_stores_what_one_string_stores() -> None:
    values = [PropertyValue(f"target/{i}", "name", f"wreck é {i}", float(i), "sauv1", i + 1)
              for i in range(5000)]
    lines = [rdf_text.pv_lines(pv) for pv in values]
    from_string, from_reader = Store(), Store()
    from_string.bulk_load("".join(lines), format=RdfFormat.N_TRIPLES)
    from_reader.bulk_load(line_reader(list(lines)), format=RdfFormat.N_TRIPLES)
    assert set(from_reader) == set(from_string) and len(from_reader) > 0


def test_free_in_slices_empties_the_list() -> None:
    items: list[object] = [object() for _ in range(2500)]
    free_in_slices(items, per_slice=1000)
    assert items == []
    with pytest.raises(ValueError, match="per_slice"):
        free_in_slices([1], per_slice=0)
