"""``roughgas-dispatcher``: runs the job queue on a Dask cluster; the single writer of results.

    roughgas-dispatcher [--db PATH] (--dask-scheduler tcp://host:8786 | --dask-cluster local |
                        --dask-cluster jobqueue [--min-workers N] [--max-workers N]) [--id ID]

``roughgas-server`` supervises one instead of its local workers when ROUGHGAS_EXECUTOR=dask; it
also runs alone, on the machine that holds the database (one dispatcher per database: a lock
file says so).  The database never leaves that machine: a Dask task gets a job's parameters and
returns its results (curves, histograms, snapshots, summary) to this process, which stores them.
One thread claims, renews and stores:

1. claim queued jobs (highest priority first, this kernel version, under this dispatcher's id
   with a lease of ROUGHGAS_LEASE_S) while fewer than in_flight_factor (2) x the cluster's
   threads are in flight, and submit each as a Dask task (task.run_task) with the job's priority
   and the key ``roughgas-job-<id>-<attempts>``;
2. renew the lease of each job in flight with the progress its task publishes (Dask pub/sub):
   at most every PROGRESS_GAP_S (more rarely when thousands are in flight, so that SQLite sees a
   few hundred renewals a second at most) and at least every lease_s / 3 without progress.  A
   "cancelled" or "lost" answer sets the task's cancel Event (it stops at its next chunk) and
   cancels its future;
3. a finished task: ``complete`` with its result.  A KernelError fails the job at once (a rerun
   fails the same way); a task lost with its worker (KilledWorker: clusters started here set
   Dask's allowed-failures to 0, so Dask does not rerun it behind roughgas's back), a worker
   with another kernel (KernelVersionMismatch) or any other error requeues it with attempts + 1,
   failed after 3 with the reason.

Restart.  The dispatcher's id is stable (ROUGHGAS_DISPATCHER_ID, default dispatcher@HOST): at
start it hands the jobs its previous run held back to the queue at once (``release_owned``,
attempts unchanged) and submits them again under the same keys, so a task still running on a
worker is reattached when Dask places it there, and otherwise runs again to the same result.
SIGTERM/SIGINT: stop claiming, hand the jobs in flight back, close the client (and the cluster
when it was started here); tasks on a cluster of one's own finish on their workers and are
reattached by a dispatcher started meanwhile.

Scheduler unreachable: nothing is claimed and nothing fails; the jobs in flight when the
connection dropped go back to the queue unchanged; /health says so (status.py); the dispatcher
tries again every RECONNECT_S and carries on when the scheduler answers.
"""
from __future__ import annotations

import argparse
import logging
import math
import os
import queue as queues
import socket
import sys
import threading
import time
from dataclasses import dataclass
from typing import Any

from ..binding import KernelError, kernel_version
from ..errors import InputError
from ..settings import Settings
from ..storage import JobQueue, JobRecord, SQLiteStorage, StorageUnavailable
from ..storage.job_queue import MAX_ATTEMPTS
from .cluster import ClusterSource
from .status import DispatcherLock, status_path, write_status
from .task import PROGRESS_TOPIC, KernelVersionMismatch, TaskSpec, cancel_event_name, run_task

log = logging.getLogger("roughgas.dispatcher")

#: the loop wakes at least this often (a finished task wakes it at once)
WAKE_S = 0.02
#: progress renewals of one job closer together than this are skipped
PROGRESS_GAP_S = 0.25
#: progress renewals a second, all jobs together, at most (the gap grows beyond)
MAX_RENEWALS_PER_S = 200.0
#: the cluster's threads are asked this often
THREADS_S = 1.0
#: a lost scheduler is asked again this often
RECONNECT_S = 2.0
#: a cancel Event that no task cleared is removed after this long
EVENT_LINGER_S = 60.0
#: an unavailable database (disk full, ...) is tried again after this long
STORAGE_RETRY_S = 1.0


@dataclass
class InFlight:
    """A claimed job and its Dask task."""
    job: JobRecord
    key: str
    future: Any
    renewed: float              # time.monotonic() of the last renewal (or of the claim)
    tau: float = 0.0
    collisions: int = 0
    fresh: bool = False         # progress newer than the last renewal


def failure(exc: BaseException, job: JobRecord) -> tuple[str, bool]:
    """The error text stored for a failed task, and whether the job may be retried."""
    if isinstance(exc, KernelError):
        return f"kernel error: {exc}", False
    attempt = f"attempt {job.attempts + 1} of {MAX_ATTEMPTS}"
    from distributed import KilledWorker

    if isinstance(exc, KilledWorker):
        worker = getattr(getattr(exc, "last_worker", None), "address", "?")
        return f"Dask worker {worker} was lost while running the job ({attempt})", True
    if isinstance(exc, KernelVersionMismatch):
        return f"{exc} ({attempt})", True
    return f"{type(exc).__name__}: {exc} ({attempt})", True


class Dispatcher:
    """Feeds a Dask cluster from ``queue`` until told to stop (see the module docstring)."""

    def __init__(self, queue: JobQueue, settings: Settings, source: ClusterSource,
                 dispatcher_id: str | None = None):
        self.queue, self.settings, self.source = queue, settings, source
        self.id = dispatcher_id or settings.dispatcher_id or f"dispatcher@{socket.gethostname()}"
        self.kernel_version = kernel_version()
        self.stop_requested = False
        self.client: Any = None
        self.in_flight: dict[str, InFlight] = {}  # by task key
        self.completed = 0
        self.queue_empty = False                  # the last claim found nothing
        self._finished: queues.SimpleQueue = queues.SimpleQueue()  # futures done (Dask threads)
        self._reports: dict[str, tuple[float, int]] = {}  # key -> progress (Dask's event loop)
        self._reports_lock = threading.Lock()
        self._threads, self._workers, self._threads_at = 0, 0, float("-inf")
        self._reconnect_at = 0.0
        self._claim_at = 0.0                     # claim again at once when more may be queued
        self._beat_at = 0.0
        self._lingering: list[tuple[float, str]] = []
        self._status_path = status_path(settings.db)
        self._error: str | None = None
        self._dashboard: str | None = None

    # -- life -----------------------------------------------------------------------------
    def run_forever(self, idle_exit_s: float | None = None) -> int:
        """Dispatch until stop is requested (or the queue and the cluster stayed idle for
        ``idle_exit_s``); returns the jobs completed."""
        recovered = self.queue.release_owned(self.id)
        self.queue.remove_worker(self.id)  # a previous run's row (its pid) goes
        if recovered:
            log.info("requeued %d jobs of a previous run of %s: %s", len(recovered), self.id,
                     recovered)
        self.queue.changed()  # the baseline
        idle_since = time.monotonic()
        try:
            while not self.stop_requested:
                self.step()
                if self.in_flight or not self.queue_empty:
                    idle_since = time.monotonic()
                elif idle_exit_s is not None and time.monotonic() - idle_since > idle_exit_s:
                    break
        finally:
            self.shutdown()
        return self.completed

    def step(self) -> None:
        """One round: connect if needed, store finished tasks, renew leases, claim and submit,
        heartbeat; then wait for a finished task or WAKE_S."""
        try:
            if self._connected():
                try:
                    self._collect()
                    self._renew()
                    self._fill()
                    self._clear_lingering()
                except OSError as exc:  # CommClosedError, TimeoutError: the scheduler is gone
                    self._lose_scheduler(f"Dask scheduler lost: {type(exc).__name__}: {exc}")
            self._beat()
        except StorageUnavailable as exc:  # disk full, read-only ...: the tasks go on meanwhile
            log.error("storage unavailable: %s; retrying in %gs", exc, STORAGE_RETRY_S)
            time.sleep(STORAGE_RETRY_S)
            return
        try:
            self._finished.put(self._finished.get(timeout=WAKE_S))
        except queues.Empty:
            pass

    def shutdown(self) -> None:
        """Hand the jobs in flight back to the queue (unchanged), close the client and a
        cluster started here, deregister."""
        released = self.queue.release_owned(self.id)
        self.in_flight.clear()
        if released:
            log.info("handed %d jobs back to the queue", len(released))
        self._close_client()
        self.source.close()
        self._write_status(reachable=False)
        try:
            self.queue.remove_worker(self.id)
        except Exception:  # the database may be gone at shutdown
            log.exception("could not deregister %s", self.id)

    # -- the scheduler --------------------------------------------------------------------
    def _connected(self) -> bool:
        if self.client is not None and self.client.status == "running":
            return True
        if self.client is not None:
            self._lose_scheduler(f"connection to the scheduler lost ({self.client.status})")
        now = time.monotonic()
        if now < self._reconnect_at:
            return False
        self._reconnect_at = now + RECONNECT_S
        try:
            client = self.source.connect()
        except Exception as exc:  # OSError, TimeoutError: the scheduler does not answer
            if self._error is None:
                log.warning("Dask scheduler %s unreachable: %s; jobs stay queued",
                            self.source.name, exc)
            self._error = f"{type(exc).__name__}: {exc}"
            self._write_status(reachable=False)
            return False
        client.subscribe_topic(PROGRESS_TOPIC, self._on_progress)
        self.client, self._error = client, None
        self._dashboard = client.dashboard_link
        self._threads_at = float("-inf")
        self._claim_at = 0.0
        log.info("connected to the Dask scheduler %s (dashboard %s)", client.scheduler.address,
                 self._dashboard)
        self._check_retries()
        self._write_status(reachable=True)
        return True

    def _check_retries(self) -> None:
        """Warn when the scheduler reruns lost tasks itself (allowed-failures > 0): the jobs
        then still finish, but without roughgas counting those attempts."""
        try:
            allowed = self.client.run_on_scheduler(
                lambda dask_scheduler: dask_scheduler.allowed_failures)
        except Exception:
            return
        if allowed:
            log.warning("the Dask scheduler reruns a task lost with its worker %d times before "
                        "reporting it: start it with DASK_DISTRIBUTED__SCHEDULER__ALLOWED_"
                        "FAILURES=0 so that roughgas counts every attempt", allowed)

    def _lose_scheduler(self, reason: str) -> None:
        """Hand the jobs in flight back (not their fault), drop the client."""
        log.warning("%s: %d jobs in flight go back to the queue", reason, len(self.in_flight))
        self.queue.release_owned(self.id)
        self.in_flight.clear()
        self._error = reason
        self._close_client()
        self._write_status(reachable=False)

    def _close_client(self) -> None:
        client, self.client = self.client, None
        if client is not None:
            try:
                client.close(timeout=2)
            except Exception:
                log.debug("closing the Dask client", exc_info=True)

    def capacity(self) -> int:
        """Tasks in flight at most: in_flight_factor x the cluster's threads (asked every
        THREADS_S); with no worker yet, a few for an adaptive cluster to grow on, else 0."""
        now = time.monotonic()
        if now - self._threads_at >= THREADS_S:
            nthreads = self.client.nthreads()
            self._threads, self._workers = sum(nthreads.values()), len(nthreads)
            self._threads_at = now
        threads = self._threads or (1 if self.source.adaptive else 0)
        return math.ceil(self.settings.in_flight_factor * threads)

    # -- claim and submit -----------------------------------------------------------------
    def _fill(self) -> None:
        """Claim and submit while below capacity, when the queue may have something: at once
        after a claim that found work or a commit by another process, else every poll_s."""
        free = self.capacity() - len(self.in_flight)
        if free <= 0:
            return
        now = time.monotonic()
        if not self.queue.changed() and now < self._claim_at:
            return
        for _ in range(free):
            job = self.queue.claim(self.id, self.settings.lease_s, self.kernel_version)
            self.queue_empty = job is None
            if job is None:
                self._claim_at = now + self.settings.poll_s
                return
            self._submit(job)
        self._claim_at = 0.0

    def _submit(self, job: JobRecord) -> None:
        spec = TaskSpec(job.id, job.attempts, job.params, job.seed, job.kernel_version,
                        self.settings.chunk_s)
        future = self.client.submit(run_task, spec, key=spec.key, priority=job.priority,
                                    pure=False, retries=0)
        self.in_flight[spec.key] = InFlight(job, spec.key, future, time.monotonic())
        future.add_done_callback(self._finished.put)
        log.debug("job %d: submitted as %s (priority %d)", job.id, spec.key, job.priority)

    # -- progress and leases --------------------------------------------------------------
    def _on_progress(self, event: tuple[float, dict[str, Any]]) -> None:
        """Dask's event loop: remember the latest progress of a key."""
        _, msg = event
        with self._reports_lock:
            self._reports[msg["key"]] = (float(msg["tau"]), int(msg["collisions"]))

    def _renew(self) -> None:
        with self._reports_lock:
            reports, self._reports = self._reports, {}
        for key, (tau, collisions) in reports.items():
            flight = self.in_flight.get(key)
            if flight is not None:
                flight.tau, flight.collisions, flight.fresh = tau, collisions, True
        now = time.monotonic()
        gap = max(PROGRESS_GAP_S, len(self.in_flight) / MAX_RENEWALS_PER_S)
        for flight in list(self.in_flight.values()):
            since = now - flight.renewed
            if since < self.settings.lease_s / 3.0 and not (flight.fresh and since >= gap):
                continue
            status = self.queue.renew(flight.job.id, self.id, self.settings.lease_s,
                                      flight.tau, flight.collisions)
            flight.renewed, flight.fresh = now, False
            if status != "ok":
                self._stop_task(flight, status)

    def _stop_task(self, flight: InFlight, status: str) -> None:
        """The job was cancelled (or its lease lost): the task stops at its next chunk."""
        from distributed import Event

        del self.in_flight[flight.key]
        name = cancel_event_name(flight.key)
        Event(name, client=self.client).set()
        flight.future.cancel()
        self._lingering.append((time.monotonic() + EVENT_LINGER_S, name))
        log.info("job %d: %s; its task %s stops at its next chunk", flight.job.id, status,
                 flight.key)

    def _clear_lingering(self) -> None:
        from distributed import Event

        now = time.monotonic()
        while self._lingering and self._lingering[0][0] <= now:
            Event(self._lingering.pop(0)[1], client=self.client).clear()

    # -- results --------------------------------------------------------------------------
    def _collect(self) -> None:
        while True:
            try:
                future = self._finished.get_nowait()
            except queues.Empty:
                return
            flight = self.in_flight.get(future.key)
            if flight is None or flight.future is not future:
                continue
            del self.in_flight[future.key]
            try:
                self._finish(flight)
            except StorageUnavailable:  # keep the result for the next round
                self.in_flight[future.key] = flight
                self._finished.put(future)
                raise

    def _finish(self, flight: InFlight) -> None:
        job, future = flight.job, flight.future
        if future.status == "cancelled":  # not by us: the scheduler went away
            self.queue.release(job.id, self.id)
            log.warning("job %d: task %s cancelled by Dask; back to the queue", job.id,
                        flight.key)
            return
        try:
            result = future.result()
        except Exception as exc:
            error, retry = failure(exc, job)
            state = self.queue.fail(job.id, self.id, error, retry=retry)
            log.error("job %d: %s -> %s", job.id, error, state)
            return
        if result is None:  # stopped by a cancel Event meant for an earlier run of the key
            self.queue.release(job.id, self.id)
            return
        if self.queue.complete(job.id, self.id, result):
            self.completed += 1
            log.info("job %d: done", job.id)

    # -- health ---------------------------------------------------------------------------
    def _beat(self) -> None:
        now = time.monotonic()
        if now < self._beat_at:
            return
        self._beat_at = now + self.settings.heartbeat_s
        self.queue.heartbeat(self.id, None)
        self._write_status(reachable=self.client is not None)

    def status(self, reachable: bool) -> dict[str, Any]:
        """What /health shows of this dispatcher (status.executor_health)."""
        scheduler = None
        if self.client is not None:
            scheduler = self.client.scheduler.address
        elif self.source.settings.dask_scheduler:
            scheduler = self.source.settings.dask_scheduler
        return {"dispatcher_id": self.id, "pid": os.getpid(), "cluster": self.source.name,
                "scheduler": scheduler, "scheduler_reachable": reachable,
                "dashboard": self._dashboard if reachable else None,
                "workers": self._workers if reachable else 0,
                "threads": self._threads if reachable else 0,
                "in_flight": len(self.in_flight),
                "capacity": math.ceil(self.settings.in_flight_factor * self._threads),
                "error": self._error}

    def _write_status(self, reachable: bool) -> None:
        try:
            write_status(self._status_path, self.status(reachable))
        except OSError:
            log.exception("could not write %s", self._status_path)


#: roughgas-dispatcher's flags: (flag, setting, type); the rest comes from ROUGHGAS_ variables
FLAGS = (("--db", "db", str), ("--dask-scheduler", "dask_scheduler", str),
         ("--dask-cluster", "dask_cluster", str), ("--dask-jobqueue", "dask_jobqueue", str),
         ("--min-workers", "min_workers", int), ("--max-workers", "max_workers", int),
         ("--in-flight-factor", "in_flight_factor", float), ("--lease-s", "lease_s", float),
         ("--id", "dispatcher_id", str))


def parse_args(argv: list[str] | None) -> tuple[argparse.Namespace, Settings]:
    parser = argparse.ArgumentParser(prog="roughgas-dispatcher",
                                     description=__doc__.split("\n")[0])
    for flag, name, kind in FLAGS:
        description = Settings.model_fields[name].description
        parser.add_argument(flag, dest=name, type=kind,
                            help=f"{description} (ROUGHGAS_{name.upper()})")
    parser.add_argument("--idle-exit", type=float, metavar="S",
                        help="exit when the queue and the cluster have been idle for S seconds")
    parser.add_argument("--log-level", default=os.environ.get("ROUGHGAS_LOG_LEVEL", "INFO"))
    args = parser.parse_args(argv)
    overrides = {name: getattr(args, name) for _, name, _ in FLAGS
                 if getattr(args, name) is not None}
    return args, Settings(**overrides)


def main(argv: list[str] | None = None) -> int:
    args, settings = parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), stream=sys.stderr,
                        format="%(asctime)s %(name)s[%(process)d] %(levelname)s %(message)s")
    lock = DispatcherLock(settings.db)
    try:
        source = ClusterSource(settings)
        lock.acquire()
    except (InputError, RuntimeError) as exc:
        allowed = getattr(exc, "allowed", None)
        log.error("%s%s", exc, f" (allowed: {allowed})" if allowed else "")
        return 2
    storage = SQLiteStorage.from_settings(settings)
    dispatcher = Dispatcher(storage, settings, source)
    from ..server import stop_on_signals  # the layer above: it starts this process
    stop_on_signals(dispatcher)
    log.info("dispatcher %s on %s: Dask cluster %s, kernel %s, lease %gs", dispatcher.id,
             settings.db, source.name, dispatcher.kernel_version, settings.lease_s)
    try:
        dispatcher.run_forever(idle_exit_s=args.idle_exit)
    finally:
        storage.close()
        lock.release()
    return 0


if __name__ == "__main__":
    sys.exit(main())
