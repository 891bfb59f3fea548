# Rule: `auvwm query` is a thin shell over ZenohClient: parse, call one operation, print
# its result as JSON on stdout; errors go to stderr with a non-zero exit code.
"""``auvwm query``: ask a vehicle's world-model server something and print JSON."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from auvwm.live.options import add_credentials_argument, credentials_of
from wm_client.api import EntityState, LinkBusy, RequestRejected, WorldModelError
from wm_client.credentials import CredentialsError
from wm_client.model import EntityRef, PropertyValue
from wm_server.arg_types import endpoint, positive_float, vehicle_id

COMMAND = "query"
HELP = "Query a vehicle's world-model server over Zenoh and print the result as JSON."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Connection options and one sub-operation."""
    parser.add_argument("--connect", type=endpoint, required=True, metavar="ENDPOINT",
                        help="the server's endpoint, tcp/HOST:PORT")
    parser.add_argument("--vehicle", type=vehicle_id, required=True,
                        help="the server's vehicle id")
    parser.add_argument("--prefix", default="auvwm", help="first chunk of every Zenoh key")
    add_credentials_argument(parser, "observer (reads) or planner (assert)")
    parser.add_argument("--timeout-s", type=positive_float, default=5.0,
                        help="wall seconds to wait for the server's reply")
    ops = parser.add_subparsers(dest="op", metavar="OP")
    ops.required = True
    latest = ops.add_parser("latest", help="latest value of an attribute")
    latest.add_argument("entity", help="entity id, e.g. target/3")
    latest.add_argument("prop", help="property, e.g. targetPosition")
    history = ops.add_parser("history", help="values of an attribute, oldest first")
    history.add_argument("entity", help="entity id, e.g. vehicle/iauv1")
    history.add_argument("prop", help="property, e.g. position")
    history.add_argument("--start", type=float, default=None, metavar="T",
                         help="only values stamped at or after T mission seconds "
                              "(default: from the first)")
    history.add_argument("--end", type=float, default=None, metavar="T",
                         help="only values stamped at or before T (default: to the last)")
    entities = ops.add_parser("entities", help="entities of a class, with latest values")
    entities.add_argument("cls", help="ontology class, e.g. Target")
    sparql = ops.add_parser("sparql", help="read-only SPARQL SELECT")
    sparql.add_argument("query", help="the SELECT query text")
    ops.add_parser("stats", help="server counters")
    ops.add_parser("backlog", help="what the server's link still owes each peer (values, "
                                   "bytes, drain time, busy)")
    asserting = ops.add_parser("assert", help="assert one value (timestamp: server time)")
    asserting.add_argument("entity", help="entity id, e.g. target/3")
    asserting.add_argument("prop", help="property, e.g. classification")
    asserting.add_argument("value", help="a JSON value: 1.5, \"text\", [1, 2, 3], true")
    asserting.add_argument("--timestamp", type=float, default=None, metavar="T",
                           help="the value's mission time stamp (default: the server's now)")


def _jsonable(obj: object) -> Any:
    if isinstance(obj, PropertyValue):
        return {"entity": obj.entity, "prop": obj.prop, "value": _jsonable(obj.value),
                "timestamp_s": obj.timestamp_s, "source": obj.source, "seq": obj.seq}
    if isinstance(obj, EntityState):
        return {"entity": obj.entity, "cls": obj.cls,
                "latest": {k: _jsonable(v) for k, v in obj.latest.items()}}
    if isinstance(obj, EntityRef):
        return obj.id
    if isinstance(obj, list | tuple):
        return [_jsonable(x) for x in obj]
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    return obj


def _call(client: Any, args: argparse.Namespace) -> object:
    if args.op == "latest":
        return client.latest(args.entity, args.prop)
    if args.op == "history":
        return client.history(args.entity, args.prop, args.start, args.end)
    if args.op == "entities":
        return client.entities(args.cls)
    if args.op == "sparql":
        return client.sparql(args.query)
    if args.op == "stats":
        return client.stats()
    if args.op == "backlog":
        from wm_client.wire import encode_backlog

        return encode_backlog(client.backlog())
    try:
        value = json.loads(args.value)
    except json.JSONDecodeError:
        value = args.value  # a bare word is a string
    return client.assert_raw([[args.entity, args.prop, value, args.timestamp]])


def run(args: argparse.Namespace) -> int:
    """Run one operation; exit 0 on success, 1 if refused, 2 if the server is unreachable
    or the credentials file cannot be used."""
    from wm_client.client import ZenohClient

    try:  # our own file, not the server's answer: a bad option (2), before any session
        credentials = credentials_of(args)
    except CredentialsError as exc:
        print(f"auvwm query: error: {exc}", file=sys.stderr)
        return 2
    try:
        with ZenohClient(args.connect, args.vehicle, prefix=args.prefix,
                         timeout_s=args.timeout_s, credentials=credentials) as client:
            result = _call(client, args)
    except RequestRejected as exc:
        print(json.dumps({"error": {"code": exc.code, "message": exc.reason}}), file=sys.stderr)
        return 1
    except LinkBusy as exc:
        print(json.dumps({"error": {"code": "busy", "message": str(exc),
                                    "retry_after_s": exc.retry_after_s}}), file=sys.stderr)
        return 1
    except WorldModelError as exc:
        print(json.dumps({"error": {"code": type(exc).__name__, "message": str(exc)}}),
              file=sys.stderr)
        return 2
    print(json.dumps(_jsonable(result), indent=2))
    return 0
