# Rule: a batch prepared when it is logged carries exactly what indexing it needs: the
# triples of every value, the Attribute nodes no earlier batch or store holds, the newest
# value per Attribute and the highest seq per source.
"""Tests of wm_server.store.indexer.prepare_batch."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from wm_client.model import PropertyValue
from wm_server.store import rdf_mapping as rdf
from wm_server.store import rdf_text
from wm_server.store.indexer import prepare_batch
from wm_server.store.wal import Position

END = Position(0, 0)
VALUES = st.lists(st.builds(
    PropertyValue,
    entity=st.sampled_from(["target/1", "target/2", "vehicle/iauv1"]),
    prop=st.sampled_from(["name", "type"]),
    value=st.text(max_size=5),
    timestamp_s=st.floats(0.0, 100.0),
    source=st.sampled_from(["sauv1", "iauv1"]),
    seq=st.integers(1, 50)), max_size=40)


@given(VALUES, st.sets(st.sampled_from([("target/1", "name"), ("target/2", "type")])))
def test_a_prepared_batch_holds_what_indexing_needs(values: list[PropertyValue],
                                                    known: set[tuple[str, str]]) -> None:
    batch = prepare_batch(END, values, lambda entity, prop: (entity, prop) in known)
    assert batch.values is values and batch.end == END
    keys = {(pv.entity, pv.prop) for pv in values}
    expected_lines = [rdf_text.pv_lines(pv) for pv in values] + [
        rdf_text.attribute_lines(*key) for key in keys - known]
    assert sorted(batch.lines) == sorted(expected_lines)
    assert batch.newest == {key: max((pv for pv in values if (pv.entity, pv.prop) == key),
                                     key=rdf.sort_key) for key in keys}
    assert batch.max_seq == {source: max(pv.seq for pv in values if pv.source == source)
                             for source in {pv.source for pv in values}}
