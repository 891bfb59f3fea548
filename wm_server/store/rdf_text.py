# Rule: the RDF mapping written as text, for the durable store's one-transaction SPARQL
# updates. It must produce exactly the triples of rdf_mapping.pv_quads & co (a test
# parses both and compares); it only avoids building a pyoxigraph object per term.
"""N-Triples lines for PropertyValues, and the SPARQL update that stores a batch."""

from __future__ import annotations

from collections.abc import Iterable
from functools import lru_cache

from wm_client.model import EntityRef, PropertyValue
from wm_server.store import rdf_mapping as rdf

_TYPE = f"<{rdf.RDF_TYPE.value}>"
_ATTRIBUTE = f"<{rdf.ATTRIBUTE.value}>"
_OF_ATTRIBUTE = f"<{rdf.OF_ATTRIBUTE.value}>"
_HAS_VALUE = f"<{rdf.HAS_VALUE.value}>"
_HAS_TIMESTAMP = f"<{rdf.HAS_TIMESTAMP.value}>"
_ABOUT_ENTITY = f"<{rdf.ABOUT_ENTITY.value}>"
_ABOUT_PROPERTY = f"<{rdf.ABOUT_PROPERTY.value}>"
_LATEST = f"<{rdf.LATEST_VALUE.value}>"
_MAX_SEQUENCE = f"<{rdf.MAX_SEQUENCE.value}>"
_DOUBLE = f"^^<{rdf.XSD_DOUBLE.value}>"
_LONG = f"^^<{rdf.XSD_LONG.value}>"
_META = f"<{rdf.META_GRAPH.value}>"


@lru_cache(maxsize=65536)
def _attribute(entity: str, prop: str) -> str:
    return f"<{rdf.attribute_node(entity, prop).value}>"


@lru_cache(maxsize=4096)
def _vehicle(source: str) -> str:
    return f"<{rdf.vehicle_node(source).value}>"


@lru_cache(maxsize=4096)
def _pv_prefix(source: str) -> str:
    # pv_node(source, seq) is this prefix followed by the seq and ">".
    node = rdf.pv_node(source, 0).value
    return "<" + node[:-1]


def _pv(source: str, seq: int) -> str:
    return f"{_pv_prefix(source)}{int(seq)}>"



@lru_cache(maxsize=65536)
def _entity(entity: str) -> str:
    return f"<{rdf.entity_node(entity).value}>"


_VECTOR = f"^^<{rdf.VECTOR.value}>"
_INTEGER = f"^^<{rdf.XSD_INTEGER.value}>"
_TRUE = f'"true"^^<{rdf.XSD_BOOLEAN.value}>'
_FALSE = f'"false"^^<{rdf.XSD_BOOLEAN.value}>'


def value_text(value: object) -> str:
    """The N-Triples form of :func:`rdf_mapping.value_term` (numbers, vectors and
    entity references written directly; strings through pyoxigraph's own escaping)."""
    kind = type(value)
    if kind is float:
        return f'"{value!r}"{_DOUBLE}'
    if kind is tuple:
        return '"' + " ".join([repr(float(c)) for c in value]) + '"' + _VECTOR  # type: ignore[attr-defined]
    if kind is bool:
        return _TRUE if value else _FALSE
    if kind is int:
        return f'"{value}"{_INTEGER}'
    if kind is EntityRef:
        return _entity(value.id)  # type: ignore[attr-defined]
    return str(rdf.value_term(value))  # type: ignore[arg-type]


def pv_lines(pv: PropertyValue) -> str:
    """The triples of :func:`rdf_mapping.pv_quads` as N-Triples lines."""
    node = f"{_pv_prefix(pv.source)}{int(pv.seq)}>"
    text = (
        f"{node} {_OF_ATTRIBUTE} {_attribute(pv.entity, pv.prop)} .\n"
        f"{node} {_HAS_VALUE} {value_text(pv.value)} .\n"
        f'{node} {_HAS_TIMESTAMP} "{float(pv.timestamp_s)!r}"{_DOUBLE} .\n'
    )
    if pv.prop == "type":
        for quad in rdf.type_quads(pv):
            text += f"{quad.subject} {_TYPE} {quad.object} .\n"
    return text


def attribute_lines(entity: str, prop: str) -> str:
    """The triples of :func:`rdf_mapping.attribute_quads`."""
    return "".join(f"{q.subject} {q.predicate} {q.object} .\n"
                   for q in rdf.attribute_quads(entity, prop))


def latest_line(pv: PropertyValue) -> str:
    """The triple of :func:`rdf_mapping.latest_quad`."""
    return f"{_attribute(pv.entity, pv.prop)} {_LATEST} {_pv(pv.source, pv.seq)} .\n"


def max_seq_line(source: str, seq: int) -> str:
    """The triple of :func:`rdf_mapping.max_seq_quad` (it belongs in the meta graph)."""
    return f'{_vehicle(source)} {_MAX_SEQUENCE} "{int(seq)}"{_LONG} .\n'


def batch_update(delete: Iterable[str], delete_meta: Iterable[str], insert: Iterable[str],
                 insert_meta: Iterable[str]) -> str:
    """One SPARQL update: delete then insert default-graph and meta-graph lines."""
    parts = []
    for keyword, lines, meta in (("DELETE DATA", "".join(delete), "".join(delete_meta)),
                                 ("INSERT DATA", "".join(insert), "".join(insert_meta))):
        if lines or meta:
            graph = f"GRAPH {_META} {{\n{meta}}}\n" if meta else ""
            parts.append(f"{keyword} {{\n{lines}{graph}}}")
    return " ;\n".join(parts)
