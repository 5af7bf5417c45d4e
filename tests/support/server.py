"""A real ``roughgas-server`` (uvicorn and its worker processes) for the tests: a subprocess in
its own process group, on a free loopback port, with its own database and log file."""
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

#: the console scripts of the environment the tests run in
BIN = Path(sys.executable).parent


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(predicate: Callable[[], Any], timeout: float, interval: float = 0.05,
             what: str = "condition") -> Any:
    """The first truthy value of predicate(), polled every interval seconds; AssertionError
    after timeout seconds."""
    end = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > end:
            raise AssertionError(f"timed out after {timeout}s waiting for {what}")
        time.sleep(interval)


class Server:
    """A ``roughgas-server`` subprocess (its own process group, so it can be killed whole).

    The user's ROUGHGAS_* variables are dropped; ``env`` adds variables of the test's own."""

    def __init__(self, db: Path, workers: int = 2, lease_s: float = 30.0,
                 token: str | None = None, env: dict[str, str] | None = None,
                 port: int | None = None, log_level: str = "info"):
        self.db, self.workers, self.lease_s, self.token = db, workers, lease_s, token
        self.port = port or free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.env = dict(env or {})
        self.log_level = log_level
        self.proc: subprocess.Popen | None = None
        self.log_path = db.with_suffix(f".{self.port}.log")

    def start(self, wait: bool = True, timeout: float = 30.0) -> "Server":
        env = {k: v for k, v in os.environ.items() if not k.startswith("ROUGHGAS_")}
        env.update(self.env)
        env.setdefault("ROUGHGAS_LOG_LEVEL", self.log_level)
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
        """Wait until the API answers and all its workers are alive."""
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

    def client(self, token: bool = True) -> httpx.Client:
        headers = {"Authorization": f"Bearer {self.token}"} if token and self.token else {}
        return httpx.Client(base_url=self.url, headers=headers, timeout=60.0)

    def health(self) -> dict[str, Any]:
        return httpx.get(self.url + "/health", timeout=10.0).json()

    def worker_pids(self) -> list[int]:
        return [w["pid"] for w in self.health()["workers"]]

    def pause(self) -> None:
        """SIGSTOP the API process: connections are accepted by the kernel, never answered."""
        assert self.proc is not None
        os.kill(self.proc.pid, signal.SIGSTOP)

    def resume(self) -> None:
        assert self.proc is not None
        os.kill(self.proc.pid, signal.SIGCONT)

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 30.0) -> int:
        """Send sig to the server alone and wait for it (SIGKILL to its group after timeout)."""
        if self.proc is None or self.proc.poll() is not None:
            return self.proc.returncode if self.proc else 0
        self.resume()
        self.proc.send_signal(sig)
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
        self._log.close()
        return self.proc.returncode

    def running(self) -> Iterator["Server"]:
        """Start, yield, then stop (SIGTERM) and make sure nothing of its group is left: the
        body of every shared server fixture."""
        self.start()
        try:
            yield self
        finally:
            try:
                self.stop(timeout=20.0)
            finally:
                self.kill_group()

    def kill_group(self) -> None:
        """SIGKILL whatever is left of the server's process group (workers included)."""
        if self.proc is None:
            return
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        if self.proc.poll() is None:
            self.proc.wait()

    def log(self) -> str:
        try:
            return self.log_path.read_text(errors="replace")
        except OSError:
            return ""
