# Rule: the durable WorldStore. add() appends the batch to a checksummed write-ahead log
# (one write; fsynced too, with group commit, when durability is `power`) and updates the
# in-memory indexes, so an acked value survives kill -9 (and a power loss); a
# background indexer moves logged batches into pyoxigraph in large bulk loads plus one
# transaction for the latest links, and the log is replayed at open. Every read sees
# every acked value: history and contains merge the not-yet-indexed batches, SPARQL and
# full scans first index them. The backlog is bounded, so indexing keeps up on average.
"""DurableStore: PropertyValues in a write-ahead log and a pyoxigraph (RocksDB) store."""

from __future__ import annotations

import os
import pathlib
import threading
import time
from collections import deque
from collections.abc import Iterable, Iterator
from typing import Any

from pyoxigraph import DefaultGraph, Store

from wm_client.model import PropertyValue
from wm_server.store import rdf_mapping as rdf
from wm_server.store.background_cpus import StoreThreadPinner, pin_thread
from wm_server.store.class_index import ClassIndex
from wm_server.store.gil_slices import free_in_slices
from wm_server.store.group_commit import GroupCommit, check_durability
from wm_server.store.indexer import Indexer, PreparedBatch, prepare_batch
from wm_server.store.open_indexes import load_indexes
from wm_server.store.sparql import run_query
from wm_server.store.wal import Position, WriteAheadLog, encode_batch

_DEFAULT = DefaultGraph()
_PV_COUNT = "SELECT (COUNT(?pv) AS ?n) WHERE { ?pv ont:ofAttribute ?a }"
MAX_BACKLOG = 250_000
"""add() waits while more than this many logged values are not yet in the RDF store."""
MIN_ROUND = 100_000
MAX_DELAY_S = 2.0
"""The indexer waits for MIN_ROUND pending values, or MAX_DELAY_S after the first one:
large rounds mean fewer, larger RocksDB files and much less compaction."""


class DurableStore:
    """A WorldStore on disk under ``data_dir`` (created if missing): ``DIR/wal`` holds the
    write-ahead log, ``DIR/rdf`` the pyoxigraph store.

    Latest values, the class of each entity and the highest seq per source are kept in
    memory (one entry per Attribute/entity/source) and rebuilt at open from the stored
    ``ont:latestValue`` links, ``ont:maxSequence`` records and the log's unindexed tail,
    so opening does not scan the history. ``max_backlog`` bounds how many acked values
    may wait for the indexer (``background=False`` indexes inside add(), for tests).
    With ``background_cpus``, the indexer thread and RocksDB's threads run only on those
    CPUs (``background_cpus.py``), leaving the others to the requests.
    """

    def __init__(self, data_dir: pathlib.Path | str, *, max_backlog: int = MAX_BACKLOG,
                 background: bool = True, durability: str = "process",
                 background_cpus: frozenset[int] | None = None) -> None:
        self.durability = check_durability(durability)
        self.data_dir = pathlib.Path(data_dir)
        self.data_dir.mkdir(parents=True, exist_ok=True)
        self.max_backlog = max_backlog
        self._lock = threading.RLock()
        self._changed = threading.Condition(self._lock)
        self._store: Store | None = Store(str(self.data_dir / "rdf"))
        self.background_cpus = background_cpus
        self._pinner = None if background_cpus is None else StoreThreadPinner(background_cpus)
        self._pin_store_threads()
        self._latest: dict[str, dict[str, PropertyValue]] = {}
        self._max_seq: dict[str, int] = {}
        self._classes = ClassIndex()
        self._count: int | None = None
        self._version = 0  # bumped by every add() that stored something
        # Logged batches not yet in the RDF store, oldest first, and their keys.
        self._pending: deque[PreparedBatch] = deque()
        self._pending_keys: set[tuple[str, int]] = set()
        self._pending_count = 0
        self._indexer = Indexer(self._store)
        self._load_indexes()
        power = self.durability == "power"
        self._wal = WriteAheadLog(self.data_dir / "wal", power_safe=power)
        for record in self._wal.replay():
            self._queue(record.end, record.values)
            for pv in record.values:
                self._note(pv)
        self._commit = GroupCommit(self._lock, self._wal) if power else None
        self._stop = False
        self._thread: threading.Thread | None = None
        if background:
            self._thread = threading.Thread(target=self._run_indexer, name="store-indexer",
                                            daemon=True)
            self._thread.start()

    # -- opening ------------------------------------------------------------------

    def _load_indexes(self) -> None:
        latest, max_seq = load_indexes(self._db)
        for pv in latest:
            self._set_latest(pv)
            self._indexer.linked[(pv.entity, pv.prop)] = pv
        self._max_seq.update(max_seq)
        self._indexer.recorded_max_seq.update(max_seq)

    # -- writes -------------------------------------------------------------------

    def add(self, values: Iterable[PropertyValue]) -> int:
        """Store the values not yet held; returns how many were new.

        When this returns the batch is in the write-ahead log and survives a process crash,
        and with durability ``power`` a power loss too (the log is fsynced first; writers
        in other threads share the fsync). Waits while the indexer is more than
        ``max_backlog`` values behind."""
        added = self.add_unsynced(values)
        self.sync()
        return added

    def sync(self) -> None:
        """With durability ``power``: return once every value added so far is on disk
        (concurrent callers share one fsync). Nothing to do with ``process``."""
        if self._commit is not None:
            self._commit.sync()

    def durability_stats(self) -> dict[str, Any]:
        """The durability mode, the values still waiting for the indexer (``backlog``),
        and with ``power`` the group commit's counters."""
        out: dict[str, Any] = {"durability": self.durability, "backlog": self._pending_count}
        if self._commit is not None:
            out.update(self._commit.stats())
        return out

    def add_unsynced(self, values: Iterable[PropertyValue]) -> int:
        """:meth:`add` without the power-loss fsync: call :meth:`sync` before the values
        are acknowledged (the service does, after releasing its own lock)."""
        with self._lock:
            store = self._db
            batch: dict[tuple[str, int], PropertyValue] = {}
            for pv in values:
                fact = (pv.source, pv.seq)
                if fact in batch:
                    continue
                # A seq above the source's highest stored one is new without a look-up.
                if pv.seq <= self._max_seq.get(pv.source, 0) and self._contains(
                        store, pv.source, pv.seq):
                    continue
                batch[fact] = pv
            if not batch:
                return 0
            new = list(batch.values())
            record = encode_batch(new)  # raises TypeError on a bad value: nothing stored
            self._wait_for_room()
            end = self._wal.append(record)
            self._queue(end, new)
            for pv in new:
                self._note(pv)
            if self._count is not None:
                self._count += len(new)
            self._version += 1
            self._changed.notify_all()
        if self._thread is None:
            with self._indexer.lock:
                self._index_all()
        return len(new)

    def _queue(self, end: Position, values: list[PropertyValue]) -> None:
        # Before _note() sees the values: an Attribute is new if nothing held it so far.
        latest = self._latest
        self._pending.append(prepare_batch(
            end, values, lambda entity, prop: prop in latest.get(entity, {})))
        self._pending_keys.update((pv.source, pv.seq) for pv in values)
        self._pending_count += len(values)

    def _note(self, pv: PropertyValue) -> None:
        key = rdf.sort_key(pv)
        current = self._latest.get(pv.entity, {}).get(pv.prop)
        if current is None or key > rdf.sort_key(current):
            self._set_latest(pv)
        if pv.seq > self._max_seq.get(pv.source, 0):
            self._max_seq[pv.source] = pv.seq

    def _set_latest(self, pv: PropertyValue) -> None:
        self._latest.setdefault(pv.entity, {})[pv.prop] = pv
        if pv.prop == "type":
            self._classes.note_latest_type(pv)

    def _wait_for_room(self) -> None:
        while self._pending_count > self.max_backlog and self._thread is not None:
            self._check_indexer()
            self._changed.wait(1.0)
        self._check_indexer()

    def _check_indexer(self) -> None:
        if self._indexer.error is not None:
            raise RuntimeError(f"the store's indexer failed: {self._indexer.error!r}")

    # -- indexing -----------------------------------------------------------------

    def _pin_store_threads(self) -> None:
        if self._pinner is not None:
            self._pinner.pin_new()

    def background_stats(self) -> dict[str, Any]:
        """The background CPU set (None: not pinned) and how many RocksDB threads are on
        it (``background_cpus.py``)."""
        cpus = self.background_cpus
        return {"cpus": None if cpus is None else sorted(cpus),
                "store_threads_pinned": 0 if self._pinner is None else len(self._pinner.pinned)}

    def _run_indexer(self) -> None:
        if self.background_cpus is not None:  # the bulk loader's threads inherit this
            pin_thread(0, self.background_cpus)
        while True:
            with self._lock:
                while not self._pending and not self._stop:
                    self._changed.wait()
                deadline = time.monotonic() + MAX_DELAY_S
                while (not self._stop and self._pending_count < MIN_ROUND
                       and time.monotonic() < deadline):
                    self._changed.wait(max(0.0, deadline - time.monotonic()))
                if self._stop:
                    return
            try:
                self._index_round()
            except Exception as exc:  # disk full, a bug: add() reports it from now on
                with self._lock:
                    self._indexer.error = exc
                    self._changed.notify_all()
                return

    def _index_round(self) -> bool:
        """Index the oldest pending batches (up to a round's worth); False if none."""
        with self._indexer.lock:
            with self._lock:
                batches = self._indexer.take(self._pending)
            if not batches:
                return False
            self._pin_store_threads()  # RocksDB may have started threads since the last
            self._indexer.index(batches)
            if self._commit is not None:
                self._db.flush()  # the RDF store holds these on disk before the log lets go
            with self._lock:
                self._wal.checkpoint(batches[-1].end)
                for batch in batches:
                    self._pending.popleft()
                    self._pending_keys.difference_update(
                        (pv.source, pv.seq) for pv in batch.values)
                    self._pending_count -= len(batch.values)
                self._changed.notify_all()
            for batch in batches:  # the last references to a round's values and lines
                free_in_slices(batch.values)
                free_in_slices(batch.lines)
            return True

    def _index_all(self) -> None:
        """Index every batch pending now (in the caller's thread). Batches logged while
        this runs are left to the indexer, so steady writes cannot keep it going."""
        self._check_indexer()
        with self._lock:
            if not self._pending:
                return
            last = self._pending[-1].end
        while True:
            with self._lock:
                if not self._pending or self._pending[0].end > last:
                    return
            if not self._index_round():
                return

    def flush(self) -> None:
        """Force the log and the RDF store to disk (a power-loss checkpoint)."""
        with self._lock:
            self._wal.sync()
            self._db.flush()

    # -- reads --------------------------------------------------------------------

    @property
    def _db(self) -> Store:
        store = self._store
        if store is None:
            raise RuntimeError(f"the store at {self.data_dir} is closed")
        return store

    def _contains(self, store: Store, source: str, seq: int) -> bool:
        # Pending first: a batch leaves it only after it is in the RDF store.
        if (source, seq) in self._pending_keys:
            return True
        node = rdf.pv_node(source, seq)
        return next(iter(store.quads_for_pattern(node, rdf.OF_ATTRIBUTE, None, _DEFAULT)),
                    None) is not None

    def contains(self, source: str, seq: int) -> bool:
        """True if the PropertyValue (source, seq) is stored."""
        with self._lock:
            return self._contains(self._db, source, seq)

    def latest(self, entity: str, prop: str) -> PropertyValue | None:
        """Newest value of the Attribute by (timestamp_s, source, seq), from memory."""
        by_prop = self._latest.get(entity)
        return None if by_prop is None else by_prop.get(prop)

    def history(
        self, entity: str, prop: str, start_s: float | None = None, end_s: float | None = None
    ) -> list[PropertyValue]:
        """Values of the Attribute with ``start_s <= timestamp_s <= end_s``, oldest first
        (one SPARQL query, the time filter inside the store, plus unindexed batches)."""
        with self._lock:
            _ = self._db  # raises if closed
            found: dict[tuple[str, int], PropertyValue] = {}
            for batch in self._pending:  # before the RDF read (see _contains)
                for pv in batch.values:
                    if pv.entity == entity and pv.prop == prop and (
                            start_s is None or pv.timestamp_s >= start_s) and (
                            end_s is None or pv.timestamp_s <= end_s):
                        found[(pv.source, pv.seq)] = pv
        for pv in self._indexer.history(entity, prop, start_s, end_s):
            found[(pv.source, pv.seq)] = pv
        return sorted(found.values(), key=rdf.sort_key)

    def entity_class(self, entity: str) -> str | None:
        """The entity's most specific class (latest ``type`` value), if known."""
        return self._classes.class_of(entity)

    def entities_of(self, cls: str) -> list[str]:
        """Ids of entities whose class is ``cls`` or a subclass, sorted."""
        with self._lock:
            return self._classes.entities_of(cls)

    def latest_of_entity(self, entity: str) -> dict[str, PropertyValue]:
        """Latest value of each property of ``entity``."""
        with self._lock:
            return dict(self._latest.get(entity, {}))

    def max_seq(self, source: str) -> int:
        """Highest seq stored from ``source`` (0 if none)."""
        return self._max_seq.get(source, 0)

    def iter_all(self) -> Iterator[PropertyValue]:
        """Every stored PropertyValue: pending batches are indexed first, then the default
        graph is streamed from disk in one scan (see :meth:`Indexer.scan`)."""
        with self._indexer.lock:
            self._index_all()
            scan = self._indexer.scan()
        return scan

    def count(self) -> int:
        """How many PropertyValues are stored (counted once, then kept up to date)."""
        count = self._count
        if count is not None:  # kept up to date by add(): no wait for an indexing round
            return count
        with self._indexer.lock, self._lock:
            if self._count is None:
                self._index_all()
                rows = run_query(self._db, _PV_COUNT)
                self._count = int(rows[0]["n"])
            return self._count

    def sparql(self, query: str) -> list[dict[str, Any]]:
        """Read-only SELECT/ASK over the default graph (see ``wm_server.store.sparql``),
        after indexing every acked value."""
        with self._indexer.lock:
            self._index_all()
            return run_query(self._db, query)

    def version(self) -> int:
        """A number that changes whenever an add() stores something (for snapshots)."""
        return self._version

    def snapshot(self, target_dir: pathlib.Path) -> int:
        """Index every acked value, then write a read-only copy of the RDF store to
        ``target_dir`` (which must not exist; hard links on the same file system, so it
        is cheap). Returns the :meth:`version` the copy holds at least. Another process may
        open the copy with ``pyoxigraph.Store.read_only`` while this store keeps writing.
        """
        with self._indexer.lock:
            version = self._version
            self._index_all()
            self._db.backup(str(target_dir))
        return version

    def index_now(self) -> None:
        """Move every acked value into the RDF store now (in the caller's thread)."""
        with self._indexer.lock:
            self._index_all()

    def backlog(self) -> int:
        """How many acked values are not yet in the RDF store."""
        return self._pending_count

    def size_bytes(self) -> int:
        """Bytes of all files under the data directory."""
        total = 0
        for root, _dirs, files in os.walk(self.data_dir):
            for name in files:
                try:
                    total += os.path.getsize(os.path.join(root, name))
                except OSError:
                    continue  # a RocksDB file compacted away while we walked
        return total

    def close(self, *, index_backlog: bool = True) -> None:
        """Index the backlog (unless ``index_backlog`` is False: the log keeps it and the
        next open replays it, so closing is quick), flush and release the store (and its
        directory lock); idempotent."""
        thread = self._thread
        with self._lock:
            if self._store is None:
                return
            self._stop = True
            self._changed.notify_all()
        if thread is not None:
            thread.join()
        with self._indexer.lock, self._lock:
            try:
                if self._indexer.error is None and index_backlog:
                    self._index_all()
            finally:
                self._wal.close()
                self._indexer.release()
                if self._store is not None:
                    self._store.flush()
                self._store = None

