"""``roughgas-server``: the API under uvicorn plus K supervised worker processes.

    roughgas-server [--db PATH] [--host 127.0.0.1] [--port 8000] [--workers K] [--lease-s S]
                    [--max-jobs-per-sweep N] [--max-n-particles N] ... (one flag per setting)

Each flag mirrors a setting of settings.Settings and its variable (ROUGHGAS_DB, ROUGHGAS_HOST,
ROUGHGAS_PORT, ROUGHGAS_WORKERS, ROUGHGAS_LEASE_S, ROUGHGAS_API_TOKEN, the caps ...); a flag wins
and is written into the environment, so the worker processes see the same configuration.  The default is 127.0.0.1:8000 with one worker per core.

The workers are separate processes (``python -m roughgas_service.worker``); with
ROUGHGAS_EXECUTOR=dask one ``roughgas-dispatcher`` process takes their place and runs the jobs on
a Dask cluster (executors/dispatcher.py).  A supervisor thread
of this process polls them and restarts any that died (with a back-off when one dies right after
starting).  On SIGTERM/SIGINT uvicorn stops serving, then every worker gets SIGTERM, hands its job
back to the queue at its next chunk and exits (SIGKILL after a grace period).  On Linux the
workers also get SIGTERM if this process dies without that (prctl PR_SET_PDEATHSIG, set by each
worker at start-up when ROUGHGAS_PARENT_PID names its supervisor).

A database that cannot be used (a read-only file system, a folder that cannot be created, a full
disk) or a setting out of range stops the server before it starts anything: one line on stderr,
"roughgas-server: cannot start: ...", and exit status 1.
"""
from __future__ import annotations

import argparse
import ctypes
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from typing import Any

from pydantic import ValidationError

log = logging.getLogger("roughgas.server")


def one_line(exc: Exception) -> str:
    """A start-up error in one line: a storage that cannot be used as it says, a setting out of
    range as ROUGHGAS_<NAME>: the reason."""
    if isinstance(exc, ValidationError):
        return "; ".join(f"ROUGHGAS_{'_'.join(map(str, e['loc'])).upper()}: {e['msg']}"
                         for e in exc.errors())
    return str(exc)


def die_with_parent(parent_pid: int) -> None:
    """Ask Linux to send this process SIGTERM when its parent dies (PR_SET_PDEATHSIG); called
    by a supervised worker at start-up (not in a preexec_fn, which is unsafe with threads).
    If the parent is already gone, exit."""
    if not sys.platform.startswith("linux"):
        return
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent_pid:
        os.kill(os.getpid(), signal.SIGTERM)


def stop_on_signals(target: Any) -> None:
    """SIGTERM and SIGINT set ``target.stop_requested`` (a worker or a dispatcher then stops at
    its next chunk or round); a process started by roughgas-server (ROUGHGAS_PARENT_PID) also
    gets SIGTERM when the server dies, however it dies."""
    def stop(signum, frame):  # noqa: ARG001
        target.stop_requested = True

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    parent = os.environ.get("ROUGHGAS_PARENT_PID")
    if parent:
        die_with_parent(int(parent))


class Supervisor:
    """Keeps ``count`` worker processes alive."""

    def __init__(self, count: int, command: list[str], poll_s: float = 0.5,
                 grace_s: float = 10.0):
        self.count, self.command = count, command
        self.poll_s, self.grace_s = poll_s, grace_s
        self.procs: list[subprocess.Popen | None] = [None] * count
        self.started: list[float] = [0.0] * count
        self.backoff: list[float] = [0.0] * count
        self.restarts = 0
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._loop, name="supervisor", daemon=True)

    def _spawn(self, i: int) -> None:
        env = dict(os.environ, ROUGHGAS_PARENT_PID=str(os.getpid()))
        self.procs[i] = subprocess.Popen(self.command, env=env)
        self.started[i] = time.monotonic()
        log.info("worker %d started (pid %d)", i, self.procs[i].pid)

    def start(self) -> None:
        with self._lock:
            for i in range(self.count):
                self._spawn(i)
        self._thread.start()

    def _loop(self) -> None:
        restart_at: dict[int, float] = {}
        while not self._stop.wait(self.poll_s):
            with self._lock:
                if self._stop.is_set():
                    return
                now = time.monotonic()
                for i, p in enumerate(self.procs):
                    if p is None or p.poll() is None:
                        continue
                    if i not in restart_at:
                        lived = now - self.started[i]
                        # back off when a worker dies right after starting (a broken install)
                        self.backoff[i] = min(30.0, max(1.0, 2 * self.backoff[i])) \
                            if lived < 5.0 else 0.0
                        restart_at[i] = now + self.backoff[i]
                        log.warning("worker %d (pid %d) exited with %s after %.1fs; restarting"
                                    " in %.0fs", i, p.pid, p.returncode, lived, self.backoff[i])
                    if now >= restart_at[i]:
                        del restart_at[i]
                        self._spawn(i)
                        self.restarts += 1

    def pids(self) -> list[int]:
        return [p.pid for p in self.procs if p is not None and p.poll() is None]

    def stop(self) -> None:
        self._stop.set()
        with self._lock:
            live = [p for p in self.procs if p is not None and p.poll() is None]
            for p in live:
                p.send_signal(signal.SIGTERM)
            end = time.monotonic() + self.grace_s
            for p in live:
                try:
                    p.wait(timeout=max(0.1, end - time.monotonic()))
                except subprocess.TimeoutExpired:
                    log.warning("worker pid %d did not stop in %.0fs; killing", p.pid,
                                self.grace_s)
                    p.kill()
                    p.wait()
        if self._thread.is_alive():
            self._thread.join(timeout=self.poll_s * 4)


def apply_flags(argv: list[str] | None = None) -> argparse.Namespace:
    """Parse the flags and write each one given into its ROUGHGAS_ variable (the database path
    made absolute), so that this process, uvicorn's app and the workers see one configuration."""
    from .settings import Settings

    parser = argparse.ArgumentParser(
        prog="roughgas-server", description="roughgas API (uvicorn) and worker processes; every "
        "flag mirrors a ROUGHGAS_ variable of the same name (a flag wins)")
    for name, field in Settings.model_fields.items():
        kind = next((t for t in (int, float) if field.annotation is t), str)
        default = "" if field.default_factory else f", default {field.default}"
        note = " (visible to other users in ps: prefer the variable)" if name == "api_token" else ""
        parser.add_argument("--" + name.replace("_", "-"), type=kind, dest=name,
                            help=f"{field.description or name} (ROUGHGAS_{name.upper()}"
                                 f"{default}){note}")
    parser.add_argument("--log-level", default=os.environ.get("ROUGHGAS_LOG_LEVEL", "info"))
    args = parser.parse_args(argv)
    for name in Settings.model_fields:
        value = getattr(args, name)
        if value is not None:
            os.environ["ROUGHGAS_" + name.upper()] = (os.path.abspath(value) if name == "db"
                                                      else str(value))
    return args


def main(argv: list[str] | None = None) -> int:
    args = apply_flags(argv)
    if "ROUGHGAS_DB" in os.environ:
        os.environ["ROUGHGAS_DB"] = os.path.abspath(os.environ["ROUGHGAS_DB"])
    os.environ.setdefault("ROUGHGAS_LOG_LEVEL", args.log_level)
    logging.basicConfig(level=args.log_level.upper(), stream=sys.stderr,
                        format="%(asctime)s %(name)s[%(process)d] %(levelname)s %(message)s")

    import uvicorn

    from .api import create_app
    from .errors import InputError
    from .settings import get_settings
    from .storage import SQLiteStorage, StorageUnavailable

    get_settings.cache_clear()
    try:
        settings = get_settings()
        if settings.executor == "dask":  # a clear error now, not a dispatcher restarting
            from .executors.cluster import ClusterSource
            ClusterSource(settings)
        storage = SQLiteStorage.from_settings(settings)  # migrates
    except (StorageUnavailable, ValidationError, InputError) as exc:
        print(f"roughgas-server: cannot start: {one_line(exc)}", file=sys.stderr)
        return 1
    app = create_app(settings, storage)

    stopping = threading.Event()

    def on_signal(signum, frame):  # uvicorn re-raises the signal after its shutdown
        stopping.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)

    if settings.executor == "dask":  # one dispatcher feeds the Dask cluster (executors/)
        supervisor = Supervisor(1, [sys.executable, "-m",
                                    "roughgas_service.executors.dispatcher"])
    else:
        supervisor = Supervisor(settings.workers,
                                [sys.executable, "-m", "roughgas_service.worker"])
    log.info("roughgas-server on http://%s:%d, db %s, %s executor, %d processes, lease %gs",
             settings.host, settings.port, settings.db, settings.executor, supervisor.count,
             settings.lease_s)
    supervisor.start()
    try:
        config = uvicorn.Config(app, host=settings.host, port=settings.port,
                                log_level=args.log_level.lower(), access_log=False)
        uvicorn.Server(config).run()
    finally:
        log.info("stopping %d workers", len(supervisor.pids()))
        supervisor.stop()
        storage.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
