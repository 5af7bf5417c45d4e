"""Fixtures of the service tests: a real ``roughgas-server`` (uvicorn + worker processes) on a
free loopback port with a temporary database (tests/support/server.py); the helpers that talk
to it are in tests/support/sweeps.py.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from support.server import Server
from support.sweeps import TOKEN


@pytest.fixture
def make_server(tmp_path):
    """Factory of servers stopped at the end of the test (killed if they do not stop)."""
    servers: list[Server] = []

    def make(**kw) -> Server:
        db = kw.pop("db", tmp_path / "roughgas.db")
        s = Server(Path(db), **kw)
        servers.append(s)
        return s

    yield make
    for s in servers:
        try:
            s.stop(timeout=20.0)
        finally:
            s.kill_group()


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """One server with 2 workers and an API token, shared by a test module."""
    db = tmp_path_factory.mktemp("srv") / "roughgas.db"
    yield from Server(db, workers=2, lease_s=10.0, token=TOKEN).running()


@pytest.fixture
def client(server):
    with server.client() as c:
        yield c
