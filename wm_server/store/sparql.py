# Rule: SPARQL reaches a store only through here, and only read-only SELECT and ASK over
# the default graph (named graphs, such as the store's meta graph, stay hidden even from
# GRAPH and FROM). SERVICE, updates (refused before the engine sees them, see
# sparql_guard), CONSTRUCT/DESCRIBE and syntax errors raise ValueError with a message that
# says what is wrong (the server turns it into an error reply to the client).
"""Run a read-only SPARQL query on a pyoxigraph Store and return plain Python rows."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import msgpack
from pyoxigraph import (
    BlankNode,
    DefaultGraph,
    Literal,
    NamedNode,
    QueryBoolean,
    QuerySolutions,
    Store,
)

from wm_client.vocabulary import ENTITY_NS, ONTOLOGY_NS
from wm_server.store.rdf_mapping import VECTOR, XSD
from wm_server.store.sparql_guard import refusal

MAX_QUERY_CHARS = 20_000
MAX_ROWS = 100_000
"""A SELECT with more solutions is refused (the reply would be unbounded)."""
MAX_RESULT_BYTES = 8 * 1024 * 1024
"""A SELECT whose solutions take more msgpack bytes is refused."""
PREFIXES = {
    "ont": ONTOLOGY_NS,
    "id": ENTITY_NS,
    "rdf": "http://www.w3.org/1999/02/22-rdf-syntax-ns#",
    "rdfs": "http://www.w3.org/2000/01/rdf-schema#",
    "xsd": XSD,
}
"""Prefixes every query may use without declaring them."""

_INTEGERS = {XSD + n for n in ("integer", "long", "int", "short", "byte", "nonNegativeInteger",
                               "positiveInteger", "unsignedLong", "unsignedInt")}
_FLOATS = {XSD + "double", XSD + "float", XSD + "decimal"}


def term_to_python(term: object) -> Any:
    """A query result term as a plain value: IRIs as strings, typed literals as numbers,
    booleans or tuples (``ont:vector``), blank nodes as ``"_:id"``; an integer msgpack
    cannot carry (beyond 64 bits) as its decimal text."""
    if isinstance(term, NamedNode):
        return term.value
    if isinstance(term, BlankNode):
        return f"_:{term.value}"
    if isinstance(term, Literal):
        datatype = term.datatype.value
        text = term.value
        try:
            if datatype in _INTEGERS:
                number = int(text)
                # beyond 64 bits msgpack cannot carry it (the reply would fail): its text
                return number if -(2**63) <= number < 2**64 else text
            if datatype in _FLOATS:
                return float(text)
            if datatype == XSD + "boolean":
                return text in ("true", "1")
            if datatype == VECTOR.value:
                return tuple(float(c) for c in text.split(" ")) if text else ()
        except ValueError:
            return text
        return text
    return str(term)


def check_query(query: object) -> str:
    """``query`` if it may be run: a string within MAX_QUERY_CHARS that neither calls a
    remote endpoint nor updates (see ``sparql_guard``); ValueError saying why not."""
    if not isinstance(query, str):
        raise ValueError(f"SPARQL query must be a string, not {type(query).__name__}")
    if len(query) > MAX_QUERY_CHARS:
        raise ValueError(f"SPARQL query longer than {MAX_QUERY_CHARS} characters")
    refused = refusal(query)
    if refused is not None:
        raise ValueError(refused)
    return query


def run_query(store: Store, query: str, *, max_rows: int | None = None,
              max_result_bytes: int = MAX_RESULT_BYTES,
              named_graphs: Sequence[NamedNode] = ()) -> list[dict[str, Any]]:
    """Run a SELECT (one dict per solution, unbound variables left out) or an ASK
    (``[{"ask": bool}]``). Raises ValueError for anything else, a query ``check_query``
    refuses, a bad query, more than ``max_rows`` (default :data:`MAX_ROWS`) solutions or
    more than ``max_result_bytes`` of them in msgpack. The dataset is the default graph
    plus ``named_graphs`` (none by default), whatever FROM / FROM NAMED the query names."""
    limit = MAX_ROWS if max_rows is None else max_rows
    check_query(query)
    try:
        # The dataset is fixed here: a query's FROM / FROM NAMED cannot widen it.
        result = store.query(query, prefixes=PREFIXES, default_graph=DefaultGraph(),
                             named_graphs=list(named_graphs))
    except SyntaxError as exc:
        detail = " ".join(str(exc).split())
        if len(detail) > 300:
            detail = detail[:300] + "..."
        raise ValueError(f"SPARQL syntax error: {detail}") from None
    if isinstance(result, QueryBoolean):
        return [{"ask": bool(result)}]
    if not isinstance(result, QuerySolutions):
        raise ValueError("only SELECT and ASK queries are allowed (not CONSTRUCT or DESCRIBE)")
    names = [v.value for v in result.variables]
    rows: list[dict[str, Any]] = []
    packer = msgpack.Packer()
    result_bytes = 0
    for solution in result:
        if len(rows) >= limit:
            raise ValueError(f"the query has more than {limit} solutions; add a LIMIT")
        row: dict[str, Any] = {}
        for index, name in enumerate(names):
            term = solution[index]
            if term is not None:
                row[name] = term_to_python(term)
        result_bytes += len(packer.pack(row))
        if result_bytes > max_result_bytes:
            raise ValueError(f"the query's solutions take more than {max_result_bytes} "
                             "bytes; add a LIMIT or select fewer variables")
        rows.append(row)
    return rows
