# Rule: the RDF mapping written as text, for the durable store's one-transaction SPARQL
# updates. It must produce exactly the triples of rdf_mapping.pv_quads & co (a test
# parses both and compares); it only avoids building a pyoxigraph object per term.
"""N-Triples lines for PropertyValues, and the SPARQL update that stores a batch."""

from __future__ import annotations

from collections.abc import Iterable
from functools import lru_cache

from wm_client.model import PropertyValue
from wm_server.store import rdf_mapping as rdf

_TYPE = f"<{rdf.RDF_TYPE.value}>"
_PV = f"<{rdf.PROPERTY_VALUE.value}>"
_ATTRIBUTE = f"<{rdf.ATTRIBUTE.value}>"
_OF_ATTRIBUTE = f"<{rdf.OF_ATTRIBUTE.value}>"
_HAS_VALUE = f"<{rdf.HAS_VALUE.value}>"
_HAS_TIMESTAMP = f"<{rdf.HAS_TIMESTAMP.value}>"
_HAS_SOURCE = f"<{rdf.HAS_SOURCE.value}>"
_HAS_SEQUENCE = f"<{rdf.HAS_SEQUENCE.value}>"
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


def _pv(source: str, seq: int) -> str:
    return f"<{rdf.pv_node(source, seq).value}>"


def pv_lines(pv: PropertyValue) -> str:
    """The triples of :func:`rdf_mapping.pv_quads` as N-Triples lines."""
    node = _pv(pv.source, pv.seq)
    text = (
        f"{node} {_TYPE} {_PV} .\n"
        f"{node} {_OF_ATTRIBUTE} {_attribute(pv.entity, pv.prop)} .\n"
        f"{node} {_HAS_VALUE} {rdf.value_term(pv.value)} .\n"
        f'{node} {_HAS_TIMESTAMP} "{float(pv.timestamp_s)!r}"{_DOUBLE} .\n'
        f"{node} {_HAS_SOURCE} {_vehicle(pv.source)} .\n"
        f'{node} {_HAS_SEQUENCE} "{int(pv.seq)}"{_LONG} .\n'
    )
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
