"""A real Dask cluster for the tests: a ``dask scheduler`` and ``dask worker`` processes on
127.0.0.1 (free ports, one thread a worker, each in its own process group, logs kept in the
test's folder), with Dask's allowed-failures set to 0 as the README asks of a scheduler that
roughgas uses."""
from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

from support.server import BIN, free_port, wait_for

DASK_ENV = {"DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "0"}


class DaskCluster:
    """``dask scheduler`` on a free port (or ``port``) and ``workers`` ``dask worker``s."""

    def __init__(self, folder: Path, workers: int = 2, port: int | None = None):
        self.folder, self.n_workers = Path(folder), workers
        self.folder.mkdir(parents=True, exist_ok=True)
        self.port = port or free_port()
        self.dashboard_port = free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.scheduler: subprocess.Popen | None = None
        self.workers: list[subprocess.Popen] = []
        self._logs: list[Any] = []

    def _spawn(self, name: str, args: list[str]) -> subprocess.Popen:
        env = {k: v for k, v in os.environ.items() if not k.startswith("ROUGHGAS_")}
        env.update(DASK_ENV)
        log = open(self.folder / f"{name}.log", "ab")
        self._logs.append(log)
        return subprocess.Popen([str(BIN / "dask"), *args], env=env, stdout=log,
                                stderr=subprocess.STDOUT, start_new_session=True)

    def start(self, timeout: float = 60.0) -> "DaskCluster":
        self.start_scheduler()
        for _ in range(self.n_workers):
            self.add_worker()
        self.wait_workers(self.n_workers, timeout)
        return self

    def start_scheduler(self) -> None:
        self.scheduler = self._spawn("scheduler", [
            "scheduler", "--host", "127.0.0.1", "--port", str(self.port),
            "--dashboard-address", f"127.0.0.1:{self.dashboard_port}"])

    def add_worker(self) -> subprocess.Popen:
        proc = self._spawn(f"worker-{len(self.workers)}", [
            "worker", self.address, "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard"])
        self.workers.append(proc)
        return proc

    def client(self, tries: int = 3) -> Any:
        """A Dask client of the scheduler.  The tests open many in quick succession (polling
        what runs), and distributed's handshake now and then trips over a message of the
        scheduler's (an AssertionError in Client._ensure_connected): a fresh connection works,
        so the handshake is tried up to ``tries`` times."""
        from distributed import Client
        for attempt in range(tries):
            try:
                return Client(self.address, timeout=30, set_as_default=False)
            except (AssertionError, OSError):
                if attempt == tries - 1:
                    raise
                time.sleep(0.2)

    def wait_workers(self, n: int, timeout: float = 60.0) -> None:
        with self.client() as c:
            c.wait_for_workers(n, timeout=timeout)

    def executing(self) -> dict[str, list[str]]:
        """The keys each worker is running right now (cancelled ones included)."""
        with self.client() as c:
            return c.run(lambda dask_worker: [ts.key for ts in dask_worker.state.executing])

    def worker_pid(self, key_prefix: str) -> int | None:
        """The pid of the worker process running a task whose key starts with key_prefix."""
        with self.client() as c:
            running = c.run(lambda dask_worker: [ts.key for ts in dask_worker.state.executing])
            for address, keys in running.items():
                if any(str(k).startswith(key_prefix) for k in keys):
                    return c.run(os.getpid, workers=[address])[address]
        return None

    def stop_scheduler(self) -> None:
        if self.scheduler is not None:
            _kill(self.scheduler)
            self.scheduler = None

    def stop(self) -> None:
        for proc in self.workers:
            _kill(proc, signal.SIGTERM)
        self.workers = []
        self.stop_scheduler()
        for log in self._logs:
            log.close()

    def log(self, name: str = "scheduler") -> str:
        return (self.folder / f"{name}.log").read_text(errors="replace")


def _kill(proc: subprocess.Popen, sig: int = signal.SIGKILL) -> None:
    """sig to the process group, SIGKILL after 10 s."""
    try:
        os.killpg(proc.pid, sig)
        proc.wait(10)
    except ProcessLookupError:
        pass
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def dask_env(**settings: str) -> dict[str, str]:
    """Variables of a roughgas-server on the Dask executor (and of its Dask clusters)."""
    env = dict(DASK_ENV, ROUGHGAS_EXECUTOR="dask")
    env.update({f"ROUGHGAS_{k.upper()}": str(v) for k, v in settings.items()})
    return env


def wait_dask_health(server: Any, predicate, timeout: float = 60.0, what: str = "") -> dict:
    """The first executor entry of /health that satisfies predicate."""
    return wait_for(lambda: (lambda e: e if predicate(e) else None)(server.health()["executor"]),
                    timeout, 0.1, what or "the executor's health")
