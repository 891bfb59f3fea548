# Rule: the one mapping between PropertyValues and RDF, shared by every store. A
# PropertyValue is a node with its value, timestamp, source and sequence; every value
# type round-trips exactly; `type` values also assert rdf:type of the class and all its
# superclasses (the only inference, done here at write time). Only pyoxigraph terms.
"""Map PropertyValues to RDF quads and back.

Layout (``ont:`` is ``wm_client.vocabulary.ONTOLOGY_NS``, ``id:`` is ``ENTITY_NS``)::

    id:pv/<source>/<seq>                  # the IRI names the fact: source and seq
        ont:ofAttribute   id:attr/<entity>/<prop> ;
        ont:hasValue      <value> ;
        ont:hasTimestamp  "<timestamp_s>"^^xsd:double .
    id:attr/<entity>/<prop>  a ont:Attribute ;
        ont:aboutEntity   id:<entity> ;
        ont:aboutProperty ont:<prop> ;
        ont:latestValue   id:pv/<source>/<seq> .      # the newest PropertyValue
    id:<entity> a ont:<Class>, ont:<Superclass>, ... . # from `type` values

Three triples per PropertyValue: its class (``rdfs:domain`` of ``ont:ofAttribute``),
its source and its sequence number are derivable and not written (the durable store's
write rate is bound by triples). Values: bool -> xsd:boolean, int -> xsd:integer,
float -> xsd:double, str -> xsd:string, EntityRef -> the entity's IRI, vector -> a
literal of datatype ``ont:vector`` whose lexical form is the components' ``repr``
separated by single spaces (the empty vector is ``""``). Bookkeeping that is not
knowledge (the highest sequence number per source) lives in the named graph ``id:meta``.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from functools import lru_cache
from urllib.parse import quote, unquote

from pyoxigraph import DefaultGraph, Literal, NamedNode, Quad

from wm_client.model import EntityRef, PropertyValue, Value
from wm_client.vocabulary import CLASS_NAMES, ENTITY_NS, ONTOLOGY_NS, superclasses

XSD = "http://www.w3.org/2001/XMLSchema#"
RDF_TYPE = NamedNode("http://www.w3.org/1999/02/22-rdf-syntax-ns#type")
XSD_BOOLEAN = NamedNode(XSD + "boolean")
XSD_INTEGER = NamedNode(XSD + "integer")
XSD_DOUBLE = NamedNode(XSD + "double")
XSD_LONG = NamedNode(XSD + "long")
XSD_STRING = NamedNode(XSD + "string")

# Modelling terms (declared in the OWL ontology, wm_server/ontology/build.py).
PROPERTY_VALUE = NamedNode(ONTOLOGY_NS + "PropertyValue")
ATTRIBUTE = NamedNode(ONTOLOGY_NS + "Attribute")
OF_ATTRIBUTE = NamedNode(ONTOLOGY_NS + "ofAttribute")
HAS_VALUE = NamedNode(ONTOLOGY_NS + "hasValue")
HAS_TIMESTAMP = NamedNode(ONTOLOGY_NS + "hasTimestamp")
HAS_SOURCE = NamedNode(ONTOLOGY_NS + "hasSource")
HAS_SEQUENCE = NamedNode(ONTOLOGY_NS + "hasSequence")
ABOUT_ENTITY = NamedNode(ONTOLOGY_NS + "aboutEntity")
ABOUT_PROPERTY = NamedNode(ONTOLOGY_NS + "aboutProperty")
LATEST_VALUE = NamedNode(ONTOLOGY_NS + "latestValue")
MAX_SEQUENCE = NamedNode(ONTOLOGY_NS + "maxSequence")
VECTOR = NamedNode(ONTOLOGY_NS + "vector")
META_GRAPH = NamedNode(ENTITY_NS + "meta")
DEFAULT = DefaultGraph()

MODELLING_TERMS: dict[str, str] = {
    "ofAttribute": "The Attribute a PropertyValue is a value of.",
    "hasValue": "The value of a PropertyValue (a literal or an entity).",
    "hasTimestamp": "When the value holds, in mission seconds.",
    "hasSource": "The vehicle that wrote the PropertyValue.",
    "hasSequence": "The source vehicle's sequence number of the PropertyValue.",
    "aboutEntity": "The entity an Attribute belongs to.",
    "aboutProperty": "The property (a vocabulary term) an Attribute is about.",
    "latestValue": "The newest PropertyValue of an Attribute by (timestamp, source, seq).",
    "maxSequence": "Bookkeeping: the highest sequence number stored from a vehicle.",
}

PV_PREFIX = ENTITY_NS + "pv/"
_ATTR_PREFIX = ENTITY_NS + "attr/"
_VEHICLE_PREFIX = ENTITY_NS + "vehicle/"


_PLAIN = re.compile(r"[A-Za-z0-9_.~-]*\Z")
_PLAIN_PATH = re.compile(r"[A-Za-z0-9_.~/-]*\Z")


def _q(text: str, safe: str = "") -> str:
    if (_PLAIN_PATH if safe else _PLAIN).match(text):
        return text
    return quote(text, safe=safe)


@lru_cache(maxsize=65536)
def entity_node(entity: str) -> NamedNode:
    """The IRI of an entity id such as ``"target/7"``."""
    return NamedNode(ENTITY_NS + _q(entity, "/"))


def entity_id(node: NamedNode) -> str:
    """The entity id of an entity IRI; ValueError if it is not one."""
    iri = node.value
    if not iri.startswith(ENTITY_NS):
        raise ValueError(f"{iri!r} is not an entity IRI")
    return unquote(iri[len(ENTITY_NS):])


@lru_cache(maxsize=4096)
def vehicle_node(source: str) -> NamedNode:
    """The IRI of a vehicle by its bare id (``"sauv1"`` -> ``id:vehicle/sauv1``)."""
    return NamedNode(_VEHICLE_PREFIX + _q(source))


def pv_node(source: str, seq: int) -> NamedNode:
    """The IRI of PropertyValue (source, seq)."""
    return NamedNode(f"{PV_PREFIX}{_q(source)}/{int(seq)}")


def pv_key(node: NamedNode) -> tuple[str, int]:
    """(source, seq) of a PropertyValue IRI; ValueError if it is not one."""
    iri = node.value
    if not iri.startswith(PV_PREFIX):
        raise ValueError(f"{iri!r} is not a PropertyValue IRI")
    source, sep, seq = iri[len(PV_PREFIX):].rpartition("/")
    if not sep or not source:
        raise ValueError(f"{iri!r} is not a PropertyValue IRI")
    try:
        return unquote(source), int(seq)
    except ValueError:
        raise ValueError(f"{iri!r} is not a PropertyValue IRI") from None


@lru_cache(maxsize=65536)
def attribute_node(entity: str, prop: str) -> NamedNode:
    """The IRI of the Attribute (entity, prop)."""
    return NamedNode(f"{_ATTR_PREFIX}{_q(entity, '/')}/{_q(prop)}")


def attribute_key(node: NamedNode) -> tuple[str, str]:
    """(entity, prop) of an Attribute IRI; ValueError if it is not one."""
    iri = node.value
    if not iri.startswith(_ATTR_PREFIX):
        raise ValueError(f"{iri!r} is not an Attribute IRI")
    entity, sep, prop = iri[len(_ATTR_PREFIX):].rpartition("/")
    if not sep or not entity:
        raise ValueError(f"{iri!r} is not an Attribute IRI")
    return unquote(entity), unquote(prop)


def class_node(name: str) -> NamedNode:
    """The IRI of an ontology class."""
    return NamedNode(ONTOLOGY_NS + _q(name))


def class_chain(name: str) -> tuple[str, ...]:
    """``name`` and its superclasses for a vocabulary class; just ``(name,)`` otherwise."""
    return superclasses(name) if name in CLASS_NAMES else (name,)


def value_term(value: Value) -> NamedNode | Literal:
    """The RDF term holding ``value``."""
    if isinstance(value, bool):
        return Literal("true" if value else "false", datatype=XSD_BOOLEAN)
    if isinstance(value, int):
        return Literal(str(value), datatype=XSD_INTEGER)
    if isinstance(value, float):
        return Literal(repr(value), datatype=XSD_DOUBLE)
    if isinstance(value, str):
        return Literal(value)
    if isinstance(value, EntityRef):
        return entity_node(value.id)
    if isinstance(value, tuple):
        return Literal(" ".join(repr(float(c)) for c in value), datatype=VECTOR)
    raise TypeError(f"cannot map a {type(value).__name__} value to RDF")


def term_value(term: object) -> Value:
    """The Python value of a term written by :func:`value_term`; ValueError otherwise."""
    if isinstance(term, NamedNode):
        return EntityRef(entity_id(term))
    if not isinstance(term, Literal):
        raise ValueError(f"unexpected value term {term!r}")
    datatype = term.datatype
    text = term.value
    if datatype == XSD_STRING:
        return text
    if datatype == XSD_DOUBLE:
        return float(text)
    if datatype == XSD_INTEGER:
        return int(text)
    if datatype == XSD_BOOLEAN:
        return text in ("true", "1")
    if datatype == VECTOR:
        return tuple(float(c) for c in text.split(" ")) if text else ()
    raise ValueError(f"unexpected value datatype {datatype.value}")


def pv_quads(pv: PropertyValue) -> list[Quad]:
    """The quads of one PropertyValue, including the type inference of ``type`` values.

    The Attribute's own quads (:func:`attribute_quads`) and the latest link are separate.
    """
    node = pv_node(pv.source, pv.seq)
    quads = [
        Quad(node, OF_ATTRIBUTE, attribute_node(pv.entity, pv.prop), DEFAULT),
        Quad(node, HAS_VALUE, value_term(pv.value), DEFAULT),
        Quad(node, HAS_TIMESTAMP, Literal(repr(float(pv.timestamp_s)), datatype=XSD_DOUBLE),
             DEFAULT),
    ]
    quads.extend(type_quads(pv))
    return quads


PV_PREDICATES = (OF_ATTRIBUTE, HAS_VALUE, HAS_TIMESTAMP)
"""The predicates every PropertyValue node carries exactly once."""
PV_QUAD_COUNT = len(PV_PREDICATES)
"""How many quads :func:`pv_quads` writes for a PropertyValue (before type inference)."""


def type_quads(pv: PropertyValue) -> list[Quad]:
    """``rdf:type`` quads of the entity if ``pv`` is a ``type`` value naming a class."""
    if pv.prop != "type" or not isinstance(pv.value, str) or not pv.value:
        return []
    subject = entity_node(pv.entity)
    return [Quad(subject, RDF_TYPE, class_node(c), DEFAULT) for c in class_chain(pv.value)]


def attribute_quads(entity: str, prop: str) -> list[Quad]:
    """The quads that describe an Attribute node."""
    node = attribute_node(entity, prop)
    return [
        Quad(node, RDF_TYPE, ATTRIBUTE, DEFAULT),
        Quad(node, ABOUT_ENTITY, entity_node(entity), DEFAULT),
        Quad(node, ABOUT_PROPERTY, NamedNode(ONTOLOGY_NS + _q(prop)), DEFAULT),
    ]


def latest_quad(pv: PropertyValue) -> Quad:
    """The link from the Attribute of ``pv`` to ``pv`` as its latest value."""
    return Quad(attribute_node(pv.entity, pv.prop), LATEST_VALUE, pv_node(pv.source, pv.seq),
                DEFAULT)


def max_seq_quad(source: str, seq: int) -> Quad:
    """The bookkeeping quad recording the highest seq stored from ``source``."""
    return Quad(vehicle_node(source), MAX_SEQUENCE, Literal(str(int(seq)), datatype=XSD_LONG),
                META_GRAPH)


def source_of(node: NamedNode) -> str:
    """The bare vehicle id of a vehicle IRI; ValueError if it is not one."""
    iri = node.value
    if not iri.startswith(_VEHICLE_PREFIX):
        raise ValueError(f"{iri!r} is not a vehicle IRI")
    return unquote(iri[len(_VEHICLE_PREFIX):])


def pv_from_quads(node: NamedNode, quads: Iterable[Quad]) -> PropertyValue | None:
    """Rebuild the PropertyValue of IRI ``node`` from the quads of that node.

    Returns None if any of its parts is missing (an incomplete node); raises ValueError
    if a part is malformed.
    """
    attr: object = None
    value: object = None
    t: object = None
    for quad in quads:
        predicate = quad.predicate
        if predicate == OF_ATTRIBUTE:
            attr = quad.object
        elif predicate == HAS_VALUE:
            value = quad.object
        elif predicate == HAS_TIMESTAMP:
            t = quad.object
    if attr is None or value is None or t is None:
        return None
    if not (isinstance(attr, NamedNode) and isinstance(t, Literal)):
        raise ValueError("malformed PropertyValue node")
    entity, prop = attribute_key(attr)
    source, seq = pv_key(node)
    return PropertyValue(entity, prop, term_value(value), float(t.value), source, seq)


def sort_key(pv: PropertyValue) -> tuple[float, str, int]:
    """The order of values of one Attribute: timestamp, then source, then seq."""
    return (pv.timestamp_s, pv.source, pv.seq)
