# Rule: the store fixtures. Every contract test runs once per WorldStore implementation;
# `reopen` gives back a store over the same data (durable only; memory tests skip it).
"""Fixtures for the store contract suite."""

from __future__ import annotations

import pathlib
from collections.abc import Callable, Iterator

import pytest

from wm_server.store import WorldStore, open_store

BACKENDS = ["memory", "durable"]


class Backend:
    """Opens stores of one kind; durable ones live under ``tmp_path``."""

    def __init__(self, kind: str, tmp_path: pathlib.Path) -> None:
        self.kind = kind
        self.dir = tmp_path / "store"
        self.opened: list[WorldStore] = []

    @property
    def durable(self) -> bool:
        return self.kind != "memory"

    def open(self) -> WorldStore:
        store = open_store(self.dir if self.durable else None)
        self.opened.append(store)
        return store

    def reopen(self, store: WorldStore) -> WorldStore:
        store.close()
        return self.open()

    def close_all(self) -> None:
        for store in self.opened:
            store.close()


@pytest.fixture(params=BACKENDS)
def backend(request: pytest.FixtureRequest, tmp_path: pathlib.Path) -> Iterator[Backend]:
    b = Backend(request.param, tmp_path)
    try:
        yield b
    finally:
        b.close_all()


@pytest.fixture
def store(backend: Backend) -> WorldStore:
    return backend.open()


StoreFactory = Callable[[], WorldStore]
