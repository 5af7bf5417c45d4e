"""Fixtures of the client tests: a real ``roughgas-server`` (uvicorn + 2 worker processes, a
temporary SQLite database, an API token) on a free loopback port, started once per session from
the venv's console script and stopped at the end; and a factory of further servers (started late,
paused, without workers...) for the error and retry tests.

Jobs are small (N = 300, tau up to 50: well under a second each) so that the whole client suite
runs in a couple of minutes on two cores; ``long_params`` is a job of minutes (elastic and
smooth: it never cools, so collisions grow linearly with tau) for the cancel and timeout tests,
which cancel it within seconds.

Helpers live here as fixtures, not as importable names: test files with the same basename as the
service's (test_models.py) make this folder a package, and fixtures need no import.
"""
from __future__ import annotations

from typing import Any, Callable, Iterator

import pytest

import roughgas
from support.server import BIN, Server, free_port, wait_for

TOKEN = "client-test-token-0123456789"
SMALL: dict[str, Any] = {"n_particles": 300, "tau_max": 50.0, "samples": 24,
                         "equilibration": 20.0}
#: minutes of work for one worker (cancelled by the tests after a few seconds)
LONG: dict[str, Any] = {"n_particles": 500, "eps": 1.0, "mu": 0.0, "beta0": 0.5,
                        "tau_max": 1e6, "samples": 20, "equilibration": 5.0}
__all__ = ["BIN", "LONG", "SMALL", "TOKEN"]


@pytest.fixture(autouse=True)
def _no_user_environment(monkeypatch):
    """The user's ROUGHGAS_URL / ROUGHGAS_API_TOKEN must not leak into the tests."""
    monkeypatch.delenv("ROUGHGAS_URL", raising=False)
    monkeypatch.delenv("ROUGHGAS_API_TOKEN", raising=False)


@pytest.fixture(scope="session")
def server(tmp_path_factory) -> Iterator[Server]:
    """The session's server: 2 workers, an API token (POSTs need it, GETs do not)."""
    db = tmp_path_factory.mktemp("client-srv") / "roughgas.db"
    s = Server(db, workers=2, token=TOKEN, lease_s=10.0, log_level="warning").start()
    yield s
    s.stop(timeout=20.0)
    s.kill_group()


@pytest.fixture
def token() -> str:
    return TOKEN


@pytest.fixture
def client(server) -> Iterator[roughgas.Client]:
    with roughgas.Client(server.url, token=TOKEN, timeout=30.0, max_retries=3,
                         backoff=0.2) as c:
        yield c


@pytest.fixture
def small() -> dict[str, Any]:
    """Parameters of a short job (well under a second)."""
    return dict(SMALL)


@pytest.fixture
def long_params() -> dict[str, Any]:
    """Parameters of a job of minutes; tests cancel it."""
    return dict(LONG)


@pytest.fixture(scope="session")
def sweep34(server) -> Iterator[roughgas.Sweep]:
    """A finished sweep of 3 points (eps 0.9, 0.8, 0.7 at mu 0.2, beta0 0.5) x 4 replicas."""
    with roughgas.Client(server.url, token=TOKEN) as c:
        sweep = c.submit(eps=[0.9, 0.8, 0.7], mu=0.2, beta0=0.5, replicas=4, seed=91,
                         label="3 points x 4 replicas", **SMALL)
        sweep.wait(progress=False, timeout=180)
        assert sweep.status.counts.done == 12
        yield sweep


@pytest.fixture
def make_server(tmp_path) -> Iterator[Callable[..., Server]]:
    """Factory of extra servers (not started; call .start()), stopped at the end of the test;
    ``db=`` reuses a database (a restart), ``port=`` a port."""
    made: list[Server] = []

    def make(db: Any = None, **kw: Any) -> Server:
        kw.setdefault("lease_s", 10.0)
        kw.setdefault("log_level", "warning")
        s = Server(db if db is not None else tmp_path / f"extra{len(made)}.db", **kw)
        made.append(s)
        return s

    yield make
    for s in made:
        s.stop(timeout=20.0)
        s.kill_group()


@pytest.fixture
def port() -> int:
    """A free loopback port (nothing listens on it)."""
    return free_port()


@pytest.fixture
def waiter() -> Callable[..., Any]:
    """``wait_for(predicate, timeout, interval, what)``."""
    return wait_for
