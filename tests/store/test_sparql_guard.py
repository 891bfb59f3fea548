"""The lexical SPARQL check: what it refuses, what it lets through, and that hostile text
cannot make it slow (it runs in the server, holding the GIL)."""

from __future__ import annotations

import time

import pytest

from wm_server.store.sparql_guard import MAX_NESTING, refusal

LENGTH = 20_000  # the longest query text a request may carry is of this order


@pytest.mark.parametrize("text", [
    "'" + "\\'" * (LENGTH // 2),         # one single quote, then escaped quotes
    "'''" + "\\'" * (LENGTH // 2),
    '"""' + 'a"' * (LENGTH // 2),
    '"' + '\\"' * (LENGTH // 2),
    "'a" * (LENGTH // 2) + "'",   # ten thousand strings, the last never closed
])
def test_unterminated_strings_are_refused_at_once(text: str) -> None:
    # with the closing quote required, every quote scanned to the end again: 1.3 s
    started = time.perf_counter()
    assert refusal("SELECT * WHERE { ?s ?p " + text) == (
        "SPARQL syntax error: a string literal is not closed")
    assert time.perf_counter() - started < 0.5


@pytest.mark.parametrize("query", [
    "SELECT * WHERE { ?s ?p 'SERVICE' }",
    'SELECT * WHERE { ?s ?p "say \\"SERVICE\\"" }',
    "SELECT * WHERE { ?s ?p '''a ''SERVICE'' b''' }",
    "SELECT * WHERE { ?s ?p ?o } # SERVICE in a comment",
    "SELECT * WHERE { ?s <http://x/SERVICE> ?o }",
    "SELECT * WHERE { ?s ?p ?o FILTER(?o = 'in service') }",
])
def test_service_is_refused_even_inside_strings_iris_and_comments(query: str) -> None:
    # exempting them is what let the engine-readable forms below through
    assert "SERVICE is not allowed" in str(refusal(query))


# Each of these passed the check of the previous main, and pyoxigraph then opened an HTTP
# connection to the IRI: the lexer and the engine split the text into different tokens.
BYPASSES = [
    # `\#` is an escaped character of a local name to the engine, a comment to a lexer
    "PREFIX e: <http://x/> SELECT * WHERE {{ BIND(e:a\\# AS ?x) SERVICE <{url}> {{ ?a ?b ?c }} }}",
    # `<2)SERVICE:#>` is an IRI to a lexer; the engine reads `<` as less-than, then
    # SERVICE with the empty prefix, then a comment `#>`
    "PREFIX : <{url}> SELECT * WHERE {{ BIND(1 AS ?a) FILTER(?a<2)SERVICE:#>\n{{ ?s ?p ?o }} }}",
    # `<'x)>` is an IRI to a lexer, so its `'` opens a string that hides SERVICE
    "SELECT * WHERE {{ BIND(1 AS ?a) FILTER(?a<'x)>') SERVICE <{url}> {{ ?s ?p ?o }} }} #'",
]


@pytest.mark.parametrize("template", BYPASSES)
def test_service_forms_the_engine_reads_are_refused_before_it_sees_them(template: str
                                                                        ) -> None:
    import socket
    import threading

    import pyoxigraph

    from wm_server.store.sparql import run_query

    calls: list[bytes] = []
    with socket.socket() as listener:
        listener.bind(("127.0.0.1", 0))
        listener.listen(4)
        listener.settimeout(0.5)

        def answer() -> None:  # hang up on every caller, so a query that calls out ends
            try:
                connection, _ = listener.accept()
            except OSError:
                return
            with connection:
                calls.append(connection.recv(64))

        thread = threading.Thread(target=answer)
        thread.start()
        query = template.format(url=f"http://127.0.0.1:{listener.getsockname()[1]}/x")
        try:
            with pytest.raises(ValueError, match="SERVICE is not allowed"):
                run_query(pyoxigraph.Store(), query)
        finally:
            thread.join(5.0)
    assert calls == []  # nobody called


@pytest.mark.parametrize("query", [
    "SELECT * WHERE " + "{" * 4000 + "}" * 4000,            # overflowed the parser's stack
    "ASK { FILTER(" + "EXISTS { FILTER(" * 1000 + "true" + ") }" * 1000 + ") }",
    "SELECT * WHERE { ?s ?p " + "(" * 100 + " ?a " + ")" * 100 + " }",  # 2.7 s to parse
])
def test_deep_nesting_is_refused_at_once(query: str) -> None:
    started = time.perf_counter()
    assert refusal(query) == f"SPARQL query nests brackets more than {MAX_NESTING} deep"
    assert time.perf_counter() - started < 0.5


def test_nesting_up_to_the_limit_is_allowed() -> None:
    query = "SELECT * WHERE " + "{" * MAX_NESTING + "}" * MAX_NESTING
    assert refusal(query) is None


@pytest.mark.parametrize("query", [
    "SELECT * WHERE { SERVICE <http://127.0.0.1:9/x> { ?s ?p ?o } }",
    "SELECT * WHERE { \\u0053ERVICE <http://127.0.0.1:9/x> { ?s ?p ?o } }",
    "SELECT * WHERE { 'a' SERVICE <http://127.0.0.1:9/x> { ?s ?p ?o } }",
])
def test_service_as_code_is_refused(query: str) -> None:
    assert refusal(query) is not None and "SERVICE" in str(refusal(query))


@pytest.mark.parametrize("query", ["INSERT DATA { <http://x/a> <http://x/b> 1 }",
                                   "load <http://127.0.0.1:9/x>", "\\u004cOAD <http://x/>"])
def test_updates_are_refused(query: str) -> None:
    assert "updates" in str(refusal(query))
