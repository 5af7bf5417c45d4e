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

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable, Iterator

import httpx
import pytest

import roughgas

TOKEN = "client-test-token-0123456789"
SMALL: dict[str, Any] = {"n_particles": 300, "tau_max": 50.0, "samples": 24,
                         "equilibration": 20.0}
#: minutes of work for one worker (cancelled by the tests after a few seconds)
LONG: dict[str, Any] = {"n_particles": 500, "eps": 1.0, "mu": 0.0, "beta0": 0.5,
                        "tau_max": 1e6, "samples": 20, "equilibration": 5.0}
BIN = Path(sys.executable).parent


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(predicate: Callable[[], Any], timeout: float, interval: float = 0.05,
             what: str = "condition") -> Any:
    end = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > end:
            raise AssertionError(f"timed out after {timeout}s waiting for {what}")
        time.sleep(interval)


class Server:
    """A ``roughgas-server`` subprocess (its own process group, so it can be killed whole)."""

    def __init__(self, db: Path, workers: int = 2, token: str | None = None,
                 port: int | None = None, lease_s: float = 10.0):
        self.db, self.workers, self.token, self.lease_s = db, workers, token, lease_s
        self.port = port or free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.proc: subprocess.Popen | None = None
        self.log_path = db.with_suffix(f".{self.port}.log")

    def start(self, wait: bool = True, timeout: float = 30.0) -> "Server":
        env = {k: v for k, v in os.environ.items() if not k.startswith("ROUGHGAS_")}
        env["ROUGHGAS_LOG_LEVEL"] = "warning"
        if self.token:
            env["ROUGHGAS_API_TOKEN"] = self.token
        self._log = open(self.log_path, "ab")
        self.proc = subprocess.Popen(
            [str(BIN / "roughgas-server"), "--db", str(self.db), "--port", str(self.port),
             "--workers", str(self.workers), "--lease-s", str(self.lease_s)],
            env=env, stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True)
        if wait:
            self.wait_up(timeout)
        return self

    def wait_up(self, timeout: float = 30.0) -> None:
        def up() -> bool:
            assert self.proc is not None
            if self.proc.poll() is not None:
                raise AssertionError(f"server exited with {self.proc.returncode}:\n{self.log()}")
            try:
                return httpx.get(self.url + "/health", timeout=2.0).json()["workers_alive"] \
                    >= self.workers
            except (httpx.HTTPError, ValueError, KeyError):
                return False
        wait_for(up, timeout, 0.1, "the server and its workers")

    def pause(self) -> None:
        """SIGSTOP the API process: connections are accepted by the kernel, never answered."""
        assert self.proc is not None
        os.kill(self.proc.pid, signal.SIGSTOP)

    def resume(self) -> None:
        assert self.proc is not None
        os.kill(self.proc.pid, signal.SIGCONT)

    def stop(self, timeout: float = 20.0) -> None:
        if self.proc is None:
            return
        if self.proc.poll() is None:
            self.resume()
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                pass
        try:  # whatever is left of the group (workers that did not stop)
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        if self.proc.poll() is None:
            self.proc.wait()
        self._log.close()

    def log(self) -> str:
        try:
            return self.log_path.read_text(errors="replace")
        except OSError:
            return ""


@pytest.fixture(autouse=True)
def _no_user_environment(monkeypatch):
    """The user's ROUGHGAS_URL / ROUGHGAS_API_TOKEN must not leak into the tests."""
    monkeypatch.delenv("ROUGHGAS_URL", raising=False)
    monkeypatch.delenv("ROUGHGAS_API_TOKEN", raising=False)


@pytest.fixture(scope="session")
def server(tmp_path_factory) -> Iterator[Server]:
    """The session's server: 2 workers, an API token (POSTs need it, GETs do not)."""
    db = tmp_path_factory.mktemp("client-srv") / "roughgas.db"
    s = Server(db, workers=2, token=TOKEN).start()
    yield s
    s.stop()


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


@pytest.fixture
def make_server(tmp_path) -> Iterator[Callable[..., Server]]:
    """Factory of extra servers (not started; call .start()), stopped at the end of the test."""
    made: list[Server] = []

    def make(**kw: Any) -> Server:
        s = Server(tmp_path / f"extra{len(made)}.db", **kw)
        made.append(s)
        return s

    yield make
    for s in made:
        s.stop()


@pytest.fixture
def port() -> int:
    """A free loopback port (nothing listens on it)."""
    return free_port()


@pytest.fixture
def waiter() -> Callable[..., Any]:
    """``wait_for(predicate, timeout, interval, what)``."""
    return wait_for
