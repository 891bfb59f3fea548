"""The vocabulary table and the value checks of the data model."""

import math

import pytest

from wm_client.model import EntityRef, InvalidKnowledge, ValueType, check_entity_id, coerce_value
from wm_client.vocabulary import is_subclass, property_term, subclasses, superclasses


def test_subclass_reasoning_follows_the_class_table():
    assert superclasses("InspectionAUV") == ("InspectionAUV", "Vehicle", "Entity")
    assert is_subclass("InspectionTask", "Entity")
    assert not is_subclass("Target", "Vehicle")
    assert set(subclasses("Vehicle")) == {"Vehicle", "SearchAUV", "InspectionAUV"}


def test_unknown_property_and_class_are_refused_with_their_name():
    with pytest.raises(InvalidKnowledge, match="warpDrive"):
        property_term("warpDrive")
    with pytest.raises(InvalidKnowledge, match="Submarine"):
        superclasses("Submarine")


@pytest.mark.parametrize("bad", ["", "target", "Target/7", "target/", "a/b c", 7])
def test_malformed_entity_ids_are_refused(bad):
    with pytest.raises(InvalidKnowledge):
        check_entity_id(bad)


def test_values_are_coerced_and_non_finite_numbers_refused():
    assert coerce_value(3, ValueType.FLOAT) == 3.0
    assert coerce_value([1, 2, 3], ValueType.VECTOR, vector_len=3) == (1.0, 2.0, 3.0)
    assert coerce_value("target/1", ValueType.REF) == EntityRef("target/1")
    for bad in (math.nan, math.inf):
        with pytest.raises(InvalidKnowledge, match="finite"):
            coerce_value(bad, ValueType.FLOAT)
    with pytest.raises(InvalidKnowledge):
        coerce_value(True, ValueType.INT)
    with pytest.raises(InvalidKnowledge, match="3 components"):
        coerce_value([1.0, 2.0], ValueType.VECTOR, vector_len=3)
