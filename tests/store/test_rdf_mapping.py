# Rule: the RDF mapping's two renderings (pyoxigraph quads for the memory mirror, text for
# the durable store's updates) write the same triples, and ids survive the IRI round trip.
"""Tests of wm_server.store.rdf_mapping and rdf_text."""

from __future__ import annotations

import pytest
from pyoxigraph import Store

from tests.store.test_contract import ROUND_TRIP_VALUES
from wm_client.model import EntityRef, PropertyValue
from wm_server.store import rdf_mapping as rdf
from wm_server.store import rdf_text

EXTRA = [PropertyValue("task/1", "type", "InspectionTask", 0.0, "sauv1", 900),
         PropertyValue("thing/x", "type", "NotAClass", 0.0, "sauv1", 901)]


def test_text_and_quads_write_the_same_triples() -> None:
    values = [PropertyValue("target/9", "name", v, float(i), "sauv1", i + 1)
              for i, v in enumerate(ROUND_TRIP_VALUES)] + EXTRA
    from_quads = Store()
    from_text = Store()
    quads = []
    for pv in values:
        quads += rdf.pv_quads(pv) + rdf.attribute_quads(pv.entity, pv.prop)
        quads += [rdf.latest_quad(pv), rdf.max_seq_quad(pv.source, pv.seq)]
    from_quads.extend(quads)
    from_text.update(rdf_text.batch_update(
        [], [],
        [rdf_text.pv_lines(pv) + rdf_text.attribute_lines(pv.entity, pv.prop)
         + rdf_text.latest_line(pv) for pv in values],
        [rdf_text.max_seq_line(pv.source, pv.seq) for pv in values]))
    assert set(from_text) == set(from_quads)
    for pv in values:
        node = rdf.pv_node(pv.source, pv.seq)
        assert rdf.pv_from_quads(node, from_text.quads_for_pattern(node, None, None)) == pv


def test_type_values_assert_all_superclasses() -> None:
    types = {str(q.object).strip("<>").rsplit("#", 1)[1] for q in rdf.type_quads(EXTRA[0])}
    assert types == {"InspectionTask", "Task", "Entity"}
    assert [str(q.object) for q in rdf.type_quads(EXTRA[1])] == [
        "<https://w3id.org/auvwm/ontology#NotAClass>"]
    assert rdf.type_quads(PropertyValue("task/1", "name", "Task", 0.0, "s", 1)) == []


@pytest.mark.parametrize("entity, prop", [("target/7", "position"),
                                          ("odd kind/a b", "weird prop/x"),
                                          ("k/ü%20", "p#q")])
def test_ids_survive_the_iri_round_trip(entity: str, prop: str) -> None:
    assert rdf.attribute_key(rdf.attribute_node(entity, prop)) == (entity, prop)
    assert rdf.entity_id(rdf.entity_node(entity)) == entity
    ref = rdf.term_value(rdf.value_term(EntityRef("target/7")))
    assert ref == EntityRef("target/7")


def test_malformed_terms_are_refused() -> None:
    from pyoxigraph import Literal, NamedNode

    with pytest.raises(ValueError, match="not an Attribute IRI"):
        rdf.attribute_key(NamedNode("https://example.org/x"))
    with pytest.raises(ValueError, match="datatype"):
        rdf.term_value(Literal("1", datatype=NamedNode("https://example.org/dt")))
    node = rdf.pv_node("sauv1", 1)
    partial = rdf.pv_quads(PropertyValue("target/1", "name", "a", 1.0, "sauv1", 1))[:2]
    assert rdf.pv_from_quads(node, partial) is None
    with pytest.raises(ValueError, match="not a PropertyValue IRI"):
        rdf.pv_key(NamedNode("https://w3id.org/auvwm/id/pv/sauv1/x"))
    assert rdf.pv_key(rdf.pv_node("odd id/ü", 12)) == ("odd id/ü", 12)
    assert str(node).startswith("<https://w3id.org/auvwm/id/pv/")
