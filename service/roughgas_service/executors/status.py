"""What /health says about the executor, and the dispatcher's lock.

The dispatcher runs in its own process; it tells the API process about itself through a small
JSON file beside the database (``<db>.dispatcher.json``), rewritten atomically at every
heartbeat and whenever the scheduler comes or goes: the scheduler's address, whether it answers,
the dashboard link, the Dask workers and threads, the tasks in flight.  ``executor_health``
reads it for /health (no Dask import in the API process).  ``DispatcherLock`` (flock on
``<db>.dispatcher.lock``, released by the kernel however the process ends) keeps a database to
one dispatcher, the single writer of the results its Dask tasks return.
"""
from __future__ import annotations

import fcntl
import json
import os
import time
from typing import Any

from ..settings import Settings


def status_path(db: str) -> str:
    return os.path.abspath(db) + ".dispatcher.json"


def write_status(path: str, status: dict[str, Any]) -> None:
    tmp = f"{path}.{os.getpid()}.tmp"
    with open(tmp, "w") as f:
        json.dump(dict(status, updated_at=time.time()), f)
    os.replace(tmp, path)


def executor_health(settings: Settings) -> dict[str, Any]:
    """The ``executor`` entry of /health: ``{"kind": "local"}``, or for the Dask executor the
    dispatcher's last status with ``dispatcher_alive`` (a status written within
    3 heartbeats + 2 s) and ``scheduler_reachable`` (False while the dispatcher is down)."""
    if settings.executor == "local":
        return {"kind": "local"}
    try:
        with open(status_path(settings.db)) as f:
            status = json.load(f)
    except (OSError, ValueError):
        status = {}
    alive = time.time() - float(status.get("updated_at", 0.0)) <= 3 * settings.heartbeat_s + 2
    out = {"kind": "dask", "dispatcher_alive": alive,
           "scheduler_reachable": bool(alive and status.get("scheduler_reachable"))}
    for key in ("dispatcher_id", "cluster", "scheduler", "dashboard", "workers", "threads",
                "in_flight", "capacity", "error"):
        out[key] = status.get(key)
    return out


class DispatcherLock:
    """An exclusive lock on ``<db>.dispatcher.lock``; RuntimeError naming the holder when
    another live process has it."""

    def __init__(self, db: str):
        self.path = os.path.abspath(db) + ".dispatcher.lock"
        self._file: Any = None

    def acquire(self) -> None:
        f = open(self.path, "a+")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            holder = f.read().strip() or "?"
            f.close()
            raise RuntimeError(f"another roughgas-dispatcher (pid {holder}) serves the database "
                               f"{self.path[:-len('.dispatcher.lock')]}: one per database")
        f.seek(0)
        f.truncate()
        f.write(str(os.getpid()))
        f.flush()
        self._file = f

    def release(self) -> None:
        if self._file is not None:
            fcntl.flock(self._file, fcntl.LOCK_UN)
            self._file.close()
            self._file = None
