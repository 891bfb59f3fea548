# Rule: Compose variable interpolation and durations, as the Compose specification
# defines them; pure string work, errors are ComposeErrors naming the field.
"""``${VAR:-default}`` interpolation and ``1m30s`` durations of Compose files."""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any


class ComposeError(ValueError):
    """The compose file is malformed or uses something the local launcher cannot run."""


# ----------------------------------------------------------------- interpolation

_VAR = re.compile(
    r"\$(?:(?P<escaped>\$)|(?P<plain>[A-Za-z_][A-Za-z0-9_]*)"
    r"|\{(?P<braced>[A-Za-z_][A-Za-z0-9_]*)(?:(?P<op>:?[-?+])(?P<arg>[^}]*))?\})"
)


def interpolate(text: str, env: Mapping[str, str], where: str = "") -> str:
    """Expand ``$VAR``, ``${VAR}``, ``${VAR:-d}``, ``${VAR-d}``, ``${VAR:?e}``, ``${VAR:+a}``.

    ``$$`` is a literal ``$``; ``where`` names the field in error messages.
    """

    def repl(match: re.Match[str]) -> str:
        if match.group("escaped"):
            return "$"
        name = match.group("plain") or match.group("braced")
        op = match.group("op")
        arg = match.group("arg") or ""
        value = env.get(name)
        if op is None:
            return value if value is not None else ""
        unset_or_empty = value is None or (op.startswith(":") and value == "")
        if op.endswith("-"):
            return arg if unset_or_empty else str(value)
        if op.endswith("?"):
            if unset_or_empty:
                raise ComposeError(f"{where}: required variable {name} is not set: {arg}")
            return str(value)
        return "" if unset_or_empty else arg  # ":+" / "+"

    return _VAR.sub(repl, text)


def interpolate_tree(node: Any, env: Mapping[str, str], where: str) -> Any:
    if isinstance(node, str):
        return interpolate(node, env, where)
    if isinstance(node, list):
        return [interpolate_tree(item, env, where) for item in node]
    if isinstance(node, dict):
        return {
            key: interpolate_tree(value, env, f"{where}.{key}" if where else str(key))
            for key, value in node.items()
        }
    return node


# ----------------------------------------------------------------- durations

_DURATION = re.compile(r"(\d+(?:\.\d+)?)(us|ms|s|m|h)")
_UNIT_S = {"us": 1e-6, "ms": 1e-3, "s": 1.0, "m": 60.0, "h": 3600.0}


def parse_duration_s(text: object, where: str) -> float:
    """A Compose duration (``1m30s``, ``500ms``, ``10s``; a bare number is seconds)."""
    if isinstance(text, int | float) and not isinstance(text, bool):
        return float(text)
    if not isinstance(text, str) or not text:
        raise ComposeError(f"{where}: expected a duration like '10s', got {text!r}")
    pos, total_s = 0, 0.0
    for match in _DURATION.finditer(text):
        if match.start() != pos:
            break
        total_s += float(match.group(1)) * _UNIT_S[match.group(2)]
        pos = match.end()
    if pos != len(text):
        raise ComposeError(f"{where}: expected a duration like '10s' or '1m30s', got {text!r}")
    return total_s
