# Rule: the two stores are interchangeable: for any sequence of writes they give the same
# answers (property-based, hypothesis, a fixed number of examples and no deadline).
"""MemoryStore and DurableStore agree on latest, history, classes and max_seq."""

from __future__ import annotations

import pathlib
import tempfile

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wm_client.model import PropertyValue
from wm_server.store import DurableStore, MemoryStore

ENTITIES = ["target/1", "vehicle/iauv1"]
PROPS = ["type", "name", "planRank"]
SOURCES = ["iauv1", "sauv1"]
CLASSES = ["Target", "InspectionAUV", "SearchAUV", "Task"]


@st.composite
def property_values(draw: st.DrawFn) -> PropertyValue:
    entity = draw(st.sampled_from(ENTITIES))
    prop = draw(st.sampled_from(PROPS))
    value: object
    if prop == "type":
        value = draw(st.sampled_from(CLASSES))
    elif prop == "name":
        value = draw(st.text(max_size=4))
    else:
        value = draw(st.integers(-3, 3))
    t = draw(st.sampled_from([0.0, 0.5, 1.0, 2.0]))
    return PropertyValue(entity, prop, value, t, draw(st.sampled_from(SOURCES)),
                         draw(st.integers(1, 12)))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.lists(property_values(), max_size=6), max_size=6),
       st.sampled_from([None, 0.5, 1.0]), st.sampled_from([None, 1.0, 2.0]))
def test_memory_and_durable_agree(batches: list[list[PropertyValue]], start_s: float | None,
                                  end_s: float | None) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        memory = MemoryStore()
        durable = DurableStore(pathlib.Path(tmp))
        try:
            for i, values in enumerate(batches):
                assert memory.add(values) == durable.add(values)
                if i == 1:
                    memory.sparql("ASK { ?s ?p ?o }")  # mirror built mid-way, then extended
            durable.close()
            durable = DurableStore(pathlib.Path(tmp))  # answers survive a reopen too
            for entity in ENTITIES:
                for prop in PROPS:
                    assert memory.latest(entity, prop) == durable.latest(entity, prop)
                    assert memory.history(entity, prop, start_s, end_s) == \
                        durable.history(entity, prop, start_s, end_s)
                assert memory.entity_class(entity) == durable.entity_class(entity)
                assert memory.latest_of_entity(entity) == durable.latest_of_entity(entity)
            for cls in ("Entity", "Vehicle", "Target", "Task", "Mission"):
                assert memory.entities_of(cls) == durable.entities_of(cls)
            for source in SOURCES:
                assert memory.max_seq(source) == durable.max_seq(source)
            assert memory.count() == durable.count()
            assert set(memory.iter_all()) == set(durable.iter_all())
            # The RDF forms are the same graph (the memory mirror is built incrementally).
            everything = "SELECT ?s ?p ?o WHERE { ?s ?p ?o }"
            as_set = [{tuple(sorted(row.items())) for row in s.sparql(everything)}
                      for s in (memory, durable)]
            assert as_set[0] == as_set[1]
        finally:
            memory.close()
            durable.close()
