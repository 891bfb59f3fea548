# Rule: the program of the SPARQL worker process. It owns nothing the server needs: it opens
# read-only snapshots of the store and answers one query at a time over its stdin/stdout
# (length-prefixed msgpack frames), so the server can kill it at any moment (a query past
# its time limit) and start another. Before anything else it gives up what a query never
# needs: the network (a fresh network namespace, where the kernel allows one), priority
# (nice 10) and unbounded memory (an address-space limit).
"""``python -m wm_server.sparql_child``: the killable SPARQL worker."""

from __future__ import annotations

import argparse
import ctypes
import os
import resource
import signal
import struct
import sys
from typing import IO, Any

import msgpack

CHILD_NICE = 10
"""Scheduling nice value of the worker from its first instruction on."""
FRAME = struct.Struct(">I")
MAX_FRAME_BYTES = 1 << 20
"""Largest request the worker reads (a query is at most 20,000 characters)."""
_CLONE_NEWNET = 0x40000000
_CLONE_NEWUSER = 0x10000000
_PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """Ask the kernel to SIGKILL this process when the server that started it dies, so a
    worker busy in a long query never outlives a killed or crashed server (Linux only)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):
        return
    if os.getppid() == 1:  # the server died before the request took effect
        os._exit(1)


def drop_network() -> bool:
    """Move this (still single-threaded) process into an empty network namespace; True if
    it worked (as root, or where unprivileged user namespaces are allowed)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
    except OSError:
        return False
    for flags in (_CLONE_NEWNET, _CLONE_NEWUSER | _CLONE_NEWNET):
        if libc.unshare(flags) == 0:
            return True
    return False


def read_frame(stream: IO[bytes]) -> Any:
    """The next request, or None at end of input."""
    head = stream.read(FRAME.size)
    if len(head) < FRAME.size:
        return None
    (size,) = FRAME.unpack(head)
    if size > MAX_FRAME_BYTES:
        raise ValueError(f"request frame of {size} bytes")
    return msgpack.unpackb(stream.read(size), raw=False)


def write_frame(stream: IO[bytes], message: object) -> None:
    """Send one reply."""
    data = msgpack.packb(message, use_bin_type=True)
    stream.write(FRAME.pack(len(data)) + data)
    stream.flush()


def serve(requests: IO[bytes], replies: IO[bytes], isolated: bool) -> None:
    """Answer requests ``{"snapshot" or "local", "query", "max_rows", "max_result_bytes"}``
    (``local``: N-Quads of the vehicle's local graph, queried alone) until the
    input ends; each reply is ``{"ok": True, "rows": [...]}`` or ``{"ok": False, "error"}``."""
    from pyoxigraph import Store

    from wm_server.store.local_graph import query_local_text
    from wm_server.store.sparql import run_query

    write_frame(replies, {"ready": True, "isolated": isolated, "pid": os.getpid()})
    opened: tuple[str, Store] | None = None
    while True:
        request = read_frame(requests)
        if request is None:
            return
        try:
            if request.get("local") is not None:  # the vehicle's own local graph, alone
                rows = query_local_text(bytes(request["local"]), str(request["query"]),
                                        max_rows=int(request["max_rows"]),
                                        max_result_bytes=int(request["max_result_bytes"]))
                write_frame(replies, {"ok": True, "rows": rows})
                continue
            path = str(request["snapshot"])
            if opened is None or opened[0] != path:
                opened = None  # drop the old snapshot before opening the new one
                opened = (path, Store.read_only(path))
            rows = run_query(opened[1], str(request["query"]),
                             max_rows=int(request["max_rows"]),
                             max_result_bytes=int(request["max_result_bytes"]))
            reply: dict[str, Any] = {"ok": True, "rows": rows}
        except ValueError as exc:
            reply = {"ok": False, "error": str(exc)}
        except MemoryError:
            reply = {"ok": False, "error": "the query needed more memory than a query may use"}
        except OSError as exc:
            reply = {"ok": False, "error": f"the store snapshot could not be read: {exc}"}
        write_frame(replies, reply)


def main(argv: list[str] | None = None) -> int:
    """Set the process up (dies with its server, no network, low priority, bounded
    memory), then serve."""
    die_with_parent()
    isolated = drop_network()
    parser = argparse.ArgumentParser(prog="python -m wm_server.sparql_child")
    parser.add_argument("--memory-bytes", type=int, default=0,
                        help="address-space limit of this process (0: none)")
    args = parser.parse_args(argv)
    os.setpriority(os.PRIO_PROCESS, 0, max(os.getpriority(os.PRIO_PROCESS, 0), CHILD_NICE))
    if args.memory_bytes > 0:
        resource.setrlimit(resource.RLIMIT_AS, (args.memory_bytes, args.memory_bytes))
    serve(sys.stdin.buffer, sys.stdout.buffer, isolated)
    return 0


if __name__ == "__main__":
    sys.exit(main())
