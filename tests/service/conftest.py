"""Fixtures of the service tests: a real ``roughgas-server`` (uvicorn + worker processes) on a
free loopback port with a temporary database, and helpers to wait on it.

Parameters are small (N of a few hundred, short tau) and seeds fixed, so that the whole service
suite runs in a few minutes on two cores.
"""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable

import httpx
import pytest

TOKEN = "test-token-0123456789"
#: a short job (well under a second)
SMALL = {"n_particles": 300, "tau_max": 50.0, "samples": 24, "equilibration": 20.0}
#: a job lasting a few seconds: smooth spheres (mu = 0) with eps near 1 cool slowly by Haff's
#: law and keep colliding (about 3.5 s for N = 500 to tau = 1e5); scaled by ROUGHGAS_TEST_LONG_TAU
LONG = {"n_particles": 500, "eps": [0.999], "mu": [0.0], "beta0": [0.5],
        "tau_max": float(os.environ.get("ROUGHGAS_TEST_LONG_TAU", "1e5")), "samples": 40,
        "equilibration": 20.0}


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
    """A roughgas-server subprocess."""

    def __init__(self, db: Path, workers: int = 2, lease_s: float = 30.0,
                 token: str | None = None, env: dict[str, str] | None = None,
                 port: int | None = None):
        self.db, self.workers, self.lease_s, self.token = db, workers, lease_s, token
        self.port = port or free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.env = dict(env or {})
        self.proc: subprocess.Popen | None = None
        self.log_path = db.with_suffix(f".{self.port}.log")

    def start(self, timeout: float = 30.0) -> "Server":
        env = {k: v for k, v in os.environ.items() if not k.startswith("ROUGHGAS_")}
        env.update(self.env)
        env["ROUGHGAS_LOG_LEVEL"] = env.get("ROUGHGAS_LOG_LEVEL", "info")
        if self.token:
            env["ROUGHGAS_API_TOKEN"] = self.token
        self._log = open(self.log_path, "ab")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "roughgas_service.server", "--db", str(self.db),
             "--port", str(self.port), "--workers", str(self.workers),
             "--lease-s", str(self.lease_s)],
            env=env, stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True)

        def up():
            if self.proc.poll() is not None:
                raise AssertionError(f"server exited with {self.proc.returncode}:\n{self.log()}")
            try:
                h = httpx.get(self.url + "/health", timeout=2.0).json()
                return h["workers_alive"] >= self.workers
            except httpx.HTTPError:
                return False

        wait_for(up, timeout, 0.1, "the server and its workers")
        return self

    def client(self, token: bool = True) -> httpx.Client:
        headers = {"Authorization": f"Bearer {self.token}"} if token and self.token else {}
        return httpx.Client(base_url=self.url, headers=headers, timeout=60.0)

    def health(self) -> dict[str, Any]:
        return httpx.get(self.url + "/health", timeout=10.0).json()

    def worker_pids(self) -> list[int]:
        return [w["pid"] for w in self.health()["workers"]]

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 30.0) -> int:
        if self.proc is None or self.proc.poll() is not None:
            return self.proc.returncode if self.proc else 0
        self.proc.send_signal(sig)
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
        self._log.close()
        return self.proc.returncode

    def kill_group(self) -> None:
        """SIGKILL the server and every worker it started (its own process group)."""
        if self.proc is not None and self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()

    def log(self) -> str:
        try:
            return self.log_path.read_text(errors="replace")
        except OSError:
            return ""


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
    s = Server(db, workers=2, lease_s=10.0, token=TOKEN).start()
    yield s
    s.stop(timeout=20.0)
    s.kill_group()


@pytest.fixture
def client(server):
    with server.client() as c:
        yield c


def post_sweep(c: httpx.Client, body: dict[str, Any], status: int = 201) -> dict[str, Any]:
    r = c.post("/sweeps", json=body)
    assert r.status_code == status, r.text
    return r.json()


def wait_sweep(c: httpx.Client, sweep_id: int, timeout: float = 60.0,
               states=("done",)) -> dict[str, Any]:
    return wait_for(lambda: (lambda s: s if s["state"] in states else None)(
        c.get(f"/sweeps/{sweep_id}").json()), timeout, 0.1, f"sweep {sweep_id} in {states}")


def wait_job(c: httpx.Client, job_id: int, pred: Callable[[dict], bool], timeout: float = 60.0,
             what: str = "job condition") -> dict[str, Any]:
    return wait_for(lambda: (lambda j: j if pred(j) else None)(c.get(f"/jobs/{job_id}").json()),
                    timeout, 0.05, what)
