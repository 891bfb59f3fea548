# Rule: the store's background CPU work runs on the background CPU set, which leaves one
# of this process's CPUs out. That work is the indexer's rounds (with the bulk loader's
# threads, which inherit the indexer thread's CPUs), RocksDB's compaction and flush
# threads, and the SPARQL worker process. On a 2-core vehicle computer they would
# otherwise fill both cores, and every thread on the `latest` path (Zenoh's, the
# callback's, the client's) would queue behind them for a time slice: p99 3-4 ms instead
# of under 1 ms (docs/security.md). Requests themselves may run on every CPU. Pinning is
# best effort: a platform without CPU affinity, or a refusal, leaves the thread where it
# was.
"""Keeping the store's background threads and the SPARQL worker off one CPU."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

STORE_THREAD_PREFIX = "rocksdb:"
"""RocksDB names its compaction threads ``rocksdb:low`` and its flush thread
``rocksdb:high``."""
AUTO = "auto"
ALL = "all"


def allowed_cpus() -> frozenset[int]:
    """The CPUs this process may run on (all of them where affinity is unknown)."""
    getter = getattr(os, "sched_getaffinity", None)
    if getter is not None:
        return frozenset(getter(0))
    return frozenset(range(os.cpu_count() or 1))


def parse_cpu_list(text: str) -> frozenset[int]:
    """``"1,3-5"`` as {1, 3, 4, 5}; ValueError for anything else (empty, negative,
    reversed range, junk)."""
    cpus: set[int] = set()
    for part in text.split(","):
        first, dash, last = part.strip().partition("-")
        if not first.isdigit() or (dash and not last.isdigit()):
            raise ValueError(f"not a CPU list (like 1,3-5): {text!r}")
        low, high = int(first), int(last) if dash else int(first)
        if high < low:
            raise ValueError(f"reversed CPU range {part.strip()!r} in {text!r}")
        cpus.update(range(low, high + 1))
    return frozenset(cpus)


def choose_background_cpus(spec: str, allowed: frozenset[int]) -> frozenset[int] | None:
    """The background CPU set for ``spec``, or None for no pinning.

    ``auto``: every allowed CPU but the lowest, where at least two are allowed (else
    None); ``all``: None; a CPU list: those CPUs, which must be allowed and must leave at
    least one allowed CPU out (ValueError otherwise: pinning to every CPU would only
    look like a choice).
    """
    if spec == ALL:
        return None
    if spec == AUTO:
        return frozenset(sorted(allowed)[1:]) if len(allowed) >= 2 else None
    cpus = parse_cpu_list(spec)
    if not cpus <= allowed:
        raise ValueError(f"CPUs {sorted(cpus - allowed)} are not available to this process "
                         f"(available: {sorted(allowed)})")
    if cpus == allowed:
        raise ValueError(f"the background CPUs {spec!r} leave no CPU for requests; use "
                         f"'{ALL}' to share every CPU")
    return cpus


def pin_thread(tid: int, cpus: frozenset[int]) -> bool:
    """Move thread ``tid`` of this process (0: the calling thread) to ``cpus``; False where
    the platform has no CPU affinity, the thread is gone, or the kernel refuses."""
    setter = getattr(os, "sched_setaffinity", None)
    if setter is None:
        return False
    try:
        setter(tid, cpus)
    except OSError:
        return False
    return True


def pin_process(pid: int, cpus: frozenset[int]) -> int:
    """Move every thread of process ``pid`` to ``cpus`` (threads it starts later inherit
    the CPUs of their creator); how many were moved."""
    try:
        tids = [int(entry.name) for entry in Path(f"/proc/{pid}/task").iterdir()
                if entry.name.isdigit()]
    except OSError:
        tids = [pid]  # no /proc: the main thread at least
    return sum(pin_thread(tid, cpus) for tid in tids)


class StoreThreadPinner:
    """Pins the store threads of this process to ``cpus`` as they appear (RocksDB starts
    its background threads when it first needs them, from whichever thread asks)."""

    def __init__(self, cpus: frozenset[int], task_dir: Path = Path("/proc/self/task")
                 ) -> None:
        self.cpus = cpus
        self.task_dir = task_dir
        self.pinned: set[int] = set()
        """Thread ids already pinned (a thread id is not reused while its thread lives)."""

    def pin_new(self) -> int:
        """Pin the store threads not seen before; how many were pinned now."""
        try:
            tids = [int(entry.name) for entry in self.task_dir.iterdir()
                    if entry.name.isdigit()]
        except OSError:
            return 0  # no /proc: nothing to find
        alive = set(tids)
        self.pinned &= alive  # ids of threads that ended may be reused
        count = 0
        for tid in _store_threads(self.task_dir, (t for t in tids if t not in self.pinned)):
            if pin_thread(tid, self.cpus):
                self.pinned.add(tid)
                count += 1
        return count


def _store_threads(task_dir: Path, tids: Iterable[int]) -> list[int]:
    found = []
    for tid in tids:
        try:
            name = (task_dir / str(tid) / "comm").read_text()
        except OSError:
            continue  # the thread ended meanwhile
        if name.startswith(STORE_THREAD_PREFIX):
            found.append(tid)
    return found
