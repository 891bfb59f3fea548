# Rule: a SPARQL text is checked before any engine sees it. The check is lexical and
# conservative: codepoint escapes are decoded first (SPARQL 1.1 section 19.2 applies them
# before parsing), then the word SERVICE is refused anywhere in the text, in any case,
# even inside an IRI, a string, a comment or a longer word. (Exempting those once let
# three forms through that the engine read as SERVICE: `e:a\#` is a local name to the
# engine but a comment to a lexer; `?a<?b)SERVICE:x#>` and `?a<'x)>' SERVICE` read as an
# IRI to a lexer but as less-than to the engine, which decides by grammar context.)
# Brackets may nest at most MAX_NESTING deep, counted the same conservative way: the
# engine's parser recurses per bracket (a few thousand overflow its stack and kill the
# process; nested collections take polynomial time). Update keywords (LOAD, INSERT, ...)
# are refused as bare words outside IRIs, strings and comments: the engine's query entry
# cannot run an update anyway, this only gives the clearer message. Pure functions; no
# engine, no I/O.
"""Refuse SPARQL that would reach out (SERVICE) or write (LOAD, INSERT, ...)."""

from __future__ import annotations

import re

_ESCAPE = re.compile(r"\\u([0-9A-Fa-f]{4})|\\U([0-9A-Fa-f]{8})")
# The terminals whose insides are not SPARQL keywords (SPARQL 1.1 grammar, section 19.8).
# Each string's closing delimiter is optional (its group is None when missing), so an
# unterminated string is consumed in one pass: with the delimiter required, every quote
# of a 20,000-character text scanned to its end again (1.3 s holding the GIL). A query
# with an unterminated string is refused (it is not valid SPARQL anyway).
_OPAQUE = re.compile(
    r"""<[^<>"{}|^`\\\x00-\x20]*>"""                          # IRIREF
    r"""|'''(?:(?:'|'')?(?:[^'\\]|\\.))*(?P<end1>''')?"""    # STRING_LITERAL_LONG1
    r'''|"""(?:(?:"|"")?(?:[^"\\]|\\.))*(?P<end2>""")?'''    # STRING_LITERAL_LONG2
    r"""|'(?:[^'\\\n\r]|\\.)*(?P<end3>')?"""                  # STRING_LITERAL1
    r'''|"(?:[^"\\\n\r]|\\.)*(?P<end4>")?'''                  # STRING_LITERAL2
    r"""|\\."""                                              # PN_LOCAL_ESC (`\#`)
    r"""|\#[^\n\r]*"""                                        # comment
    r"""|[?$]\w+""",                                          # VAR1, VAR2
    re.DOTALL,
)
_STRING_ENDS = ("end1", "end2", "end3", "end4")
MAX_NESTING = 64
"""Deepest bracket nesting (``{``, ``(``, ``[`` together) a query may have."""
_NOT_BRACKETS = re.compile(r"[^{}()\[\]]+")
_OUTBOUND = re.compile("SERVICE", re.IGNORECASE)
_UPDATE = re.compile(
    r"(?<![\w:])(?:INSERT|DELETE|LOAD|CLEAR|CREATE|DROP|COPY|MOVE|ADD|WITH)(?![\w:])",
    re.IGNORECASE,
)


def _unescape(match: re.Match[str]) -> str:
    code = int(match.group(1) or match.group(2), 16)
    return chr(code) if code <= 0x10FFFF else "\ufffd"


def _blank(text: str) -> tuple[str, bool]:
    """``code_of`` of an unescaped text, and whether some string literal lacks its
    closing delimiter."""
    unterminated = False

    def blank(match: re.Match[str]) -> str:
        nonlocal unterminated
        opener = match.group(0)[:1]
        if opener in ("'", '"'):
            ends = [match.group(name) for name in _STRING_ENDS]
            unterminated = unterminated or all(end is None for end in ends)
        return " "

    return _OPAQUE.sub(blank, text), unterminated


def code_of(query: str) -> str:
    """``query`` with escapes decoded and IRIs, strings and comments blanked: what is left
    is keywords, names, variables and punctuation."""
    return _blank(_ESCAPE.sub(_unescape, query))[0]


def nesting(text: str) -> int:
    """The deepest bracket nesting of ``text``, every bracket counted (even in strings)."""
    depth = deepest = 0
    for char in _NOT_BRACKETS.sub("", text):
        if char in "{([":
            depth += 1
            if depth > deepest:
                deepest = depth
        elif depth:
            depth -= 1
    return deepest


def refusal(query: str) -> str | None:
    """Why ``query`` must not run (None if it may): it names SERVICE, nests brackets too
    deep, is an update, or has a string that never ends."""
    text = _ESCAPE.sub(_unescape, query)
    if _OUTBOUND.search(text):
        return ("SPARQL SERVICE is not allowed: the server never queries other endpoints "
                "on a client's behalf (the word is refused anywhere in a query, even in a "
                "string, IRI or comment)")
    if nesting(text) > MAX_NESTING:
        return f"SPARQL query nests brackets more than {MAX_NESTING} deep"
    code, unterminated = _blank(text)
    if unterminated:
        return "SPARQL syntax error: a string literal is not closed"
    if _UPDATE.search(code):
        return ("SPARQL updates are not allowed: the store answers read-only SELECT and ASK "
                "queries only")
    return None
