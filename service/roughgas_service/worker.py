"""``roughgas-worker``: a process that claims jobs from storage and runs them through the kernel.

Never a thread of the web server: ``roughgas-server`` starts K of these, and more can join from
other shells (``roughgas-worker --db PATH``).  One job at a time:

1. ``claim`` a queued job (with a lease of ROUGHGAS_LEASE_S seconds) for this kernel version.
   An idle worker asks ``storage.changed()`` (a lock-free read of a counter) every WAKE_S (5 ms)
   and claims when another process committed something, or every ROUGHGAS_POLL_S anyway (a
   lease may have expired without a commit);
2. run it through ``runner.execute`` (the same code as a Dask task's): equilibration and run in
   chunks of about ROUGHGAS_CHUNK_S (0.5 s).  After a chunk the lease is renewed with the
   progress (tau, collisions; 0 during equilibration), skipped when the last renewal is under
   RENEW_MIN_S (20 ms) old, except at the last stop; the answer tells of a cancellation
   ("cancelled") or a lost lease ("lost"), and either stops the kernel there.  SIGTERM/SIGINT
   also stop at the next chunk: the job is released unchanged to the queue and the worker exits;
3. ``complete`` with what the run returns: curves, histograms, snapshots, both theories' curves
   on the same tau grid and ``analysis.summarize``'s summary.

Errors: a KernelError (deterministic: a rerun would fail the same way) fails the job at once with
the kernel's message; any other exception requeues it (attempts + 1, failed after 3).  A storage
outage (StorageUnavailable: disk full, read-only, locked) is no error of the job: every queue
call waits it out and is retried (PatientQueue), so no attempt is spent and work resumes when the
disk does.
"""
from __future__ import annotations

import argparse
import logging
import os
import socket
import sys
import time
import traceback
import uuid
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Callable

from .binding import KernelError, kernel_version
from .jobs import decode_params
from .runner import Stopped, execute
from .settings import Settings, get_settings
from .storage import JobQueue, JobRecord, JobResult, SQLiteStorage, StorageUnavailable

log = logging.getLogger("roughgas.worker")

#: an idle worker asks storage.changed() this often (and claims when it says so, or every poll_s)
WAKE_S = 0.005
#: progress renewals closer together than this are skipped (not the first, not the last stop)
RENEW_MIN_S = 0.02


class PatientQueue:
    """A JobQueue that waits out ``StorageUnavailable`` (disk full, read-only, locked): every
    call is retried, with a backoff from ``first_wait_s`` doubling to ``max_wait_s``, until it
    goes through, so a job's lease renewal or its results wait for the disk instead of failing
    the job and spending one of its attempts.  The outage is logged once, and its end once.
    When ``stopping()`` says so (SIGTERM), a call that cannot go through raises as it is."""

    def __init__(self, queue: JobQueue, stopping: Callable[[], bool],
                 first_wait_s: float = 0.1, max_wait_s: float = 5.0):
        self.queue, self.stopping = queue, stopping
        self.first_wait_s, self.max_wait_s = first_wait_s, max_wait_s

    def __getattr__(self, name: str) -> Any:
        method = getattr(self.queue, name)
        if not callable(method):
            return method

        def patiently(*args: Any, **kwargs: Any) -> Any:
            wait, waited = self.first_wait_s, False
            while True:
                try:
                    out = method(*args, **kwargs)
                except StorageUnavailable as exc:
                    if self.stopping():
                        raise
                    if not waited:
                        log.warning("%s; %s waits and retries", exc, name)
                        waited = True
                    time.sleep(wait)
                    wait = min(self.max_wait_s, 2.0 * wait)
                    continue
                if waited:
                    log.warning("storage available again: %s went through", name)
                return out

        return patiently


class Worker:
    """Claims and runs jobs from ``storage`` until told to stop."""

    def __init__(self, storage: JobQueue, settings: Settings | None = None,
                 worker_id: str | None = None, initial_budget: int = 50_000,
                 min_budget: int = 2_000):
        """``initial_budget`` and ``min_budget``: the event budget of a job's first kernel call,
        and the least one (the budget adapts to about 0.8 chunk_s per call, runner.Chunks)."""
        #: every queue call waits out a storage outage (PatientQueue) instead of failing the job
        self.storage = PatientQueue(storage, lambda: self.stop_requested)
        self.initial_budget, self.min_budget = int(initial_budget), int(min_budget)
        self.settings = settings or get_settings()
        self.id = worker_id or f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:6]}"
        self.kernel_version = kernel_version()
        self.stop_requested = False
        self._last_beat = 0.0
        self._last_renew = 0.0
        self.current_job: int | None = None
        #: the theory curves are computed beside the kernel (its calls release the GIL);
        #: analysis.cached_theory_curves remembers them for replicas
        self._theory_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="theory")

    # -- loop -----------------------------------------------------------------------------
    def beat(self, force: bool = False) -> None:
        now = time.monotonic()
        if force or now - self._last_beat >= self.settings.heartbeat_s:
            self.storage.heartbeat(self.id, self.current_job)
            self._last_beat = now

    def run_forever(self, max_jobs: int | None = None, idle_exit_s: float | None = None) -> int:
        """Run jobs until stop is requested, ``max_jobs`` were run, or the queue stayed empty for
        ``idle_exit_s`` seconds.  Returns the number of jobs run."""
        done = 0
        idle_since = time.monotonic()
        self.beat(force=True)
        self.storage.changed()  # the baseline: the first claim below sees everything before it
        try:
            while not self.stop_requested and (max_jobs is None or done < max_jobs):
                job = self.storage.claim(self.id, self.settings.lease_s, self.kernel_version)
                if job is None:
                    if idle_exit_s is not None and time.monotonic() - idle_since > idle_exit_s:
                        break
                    self.beat()
                    self._idle(self.settings.poll_s)
                    continue
                self.run_job(job)
                self._after_job()
                done += 1
                idle_since = time.monotonic()
        finally:
            try:
                self.storage.remove_worker(self.id)
            except Exception:  # the database may be gone at shutdown
                log.exception("could not deregister worker %s", self.id)
        return done

    def _idle(self, seconds: float) -> None:
        """Wait up to ``seconds`` for work: return early (within WAKE_S) when storage.changed()
        reports a commit by someone else (e.g. a sweep posted), or when stop is requested."""
        end = time.monotonic() + seconds
        while not self.stop_requested:
            left = end - time.monotonic()
            if left <= 0.0:
                return
            time.sleep(min(WAKE_S, left))
            if self.storage.changed():
                return

    # -- one job --------------------------------------------------------------------------
    def run_job(self, job: JobRecord) -> str:
        """Run a claimed job to its end; returns "done", "cancelled", "lost", "released",
        "failed" or "queued" (requeued after an unexpected error)."""
        self.current_job = job.id
        self.beat(force=True)
        log.info("job %d: start (attempt %d)", job.id, job.attempts + 1)
        try:
            result = self._execute(job)
        except Stopped as stop:
            if stop.reason == "shutdown":
                self.storage.release(job.id, self.id)
                return "released"
            log.info("job %d: %s", job.id, stop.reason)
            return stop.reason
        except KernelError as exc:
            log.error("job %d: kernel error: %s", job.id, exc)
            return self.storage.fail(job.id, self.id, f"kernel error: {exc}", retry=False) or "lost"
        except Exception as exc:  # anything else may be transient: retry up to max_attempts
            log.error("job %d: %s", job.id, traceback.format_exc())
            return self.storage.fail(job.id, self.id, f"{type(exc).__name__}: {exc}",
                                     retry=True) or "lost"
        finally:
            self.current_job = None
        if not self.storage.complete(job.id, self.id, result):
            return "lost"
        log.info("job %d: done", job.id)
        return "done"

    def _after_job(self) -> None:
        try:
            self.beat(force=True)  # show the worker free at once (/health)
        except Exception:
            log.exception("heartbeat failed")

    def _renew(self, job_id: int, tau: float, collisions: int) -> None:
        status = self.storage.renew(job_id, self.id, self.settings.lease_s, tau, collisions)
        self._last_renew = time.monotonic()
        if status != "ok":
            raise Stopped(status)
        if self.stop_requested:
            raise Stopped("shutdown")
        self.beat()

    def _progress(self, job_id: int, tau: float, collisions: int, last: bool) -> None:
        """After a chunk: renew with the progress, unless the last renewal is less than
        RENEW_MIN_S (a tenth of the lease at most) old and this is not the job's last stop
        (many short stops would otherwise cost a write each); a stop request counts at once."""
        gap = min(RENEW_MIN_S, self.settings.lease_s / 10.0)
        if last or time.monotonic() - self._last_renew >= gap:
            self._renew(job_id, tau, collisions)
        elif self.stop_requested:
            raise Stopped("shutdown")

    # -- the kernel -----------------------------------------------------------------------
    def _execute(self, job: JobRecord) -> JobResult:
        self._renew(job.id, 0.0, 0)
        return execute(decode_params(job.params), job.seed,
                       lambda tau, collisions, last: self._progress(job.id, tau, collisions,
                                                                    last),
                       chunk_s=self.settings.chunk_s, worker=self.id,
                       initial_budget=self.initial_budget, min_budget=self.min_budget,
                       theory_pool=self._theory_pool)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="roughgas-worker", description=__doc__.split("\n")[0])
    parser.add_argument("--db", help="SQLite database (default: ROUGHGAS_DB or ./data/roughgas.db)")
    parser.add_argument("--lease-s", type=float, help="job lease in seconds (ROUGHGAS_LEASE_S)")
    parser.add_argument("--max-jobs", type=int, help="exit after this many jobs")
    parser.add_argument("--idle-exit", type=float, metavar="S",
                        help="exit when the queue has been empty for S seconds")
    parser.add_argument("--id", help="worker id (default host:pid:random)")
    parser.add_argument("--log-level", default=os.environ.get("ROUGHGAS_LOG_LEVEL", "INFO"))
    args = parser.parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), stream=sys.stderr,
                        format="%(asctime)s %(name)s[%(process)d] %(levelname)s %(message)s")
    settings = get_settings()
    overrides = {k: v for k, v in (("db", args.db), ("lease_s", args.lease_s)) if v is not None}
    if overrides:
        settings = settings.model_copy(update=overrides)
    storage = SQLiteStorage.from_settings(settings)
    worker = Worker(storage, settings, args.id)
    from .server import stop_on_signals  # the layer above: it starts this process
    stop_on_signals(worker)
    log.info("worker %s on %s (kernel %s, lease %gs)", worker.id, settings.db,
             worker.kernel_version, settings.lease_s)
    worker.run_forever(max_jobs=args.max_jobs, idle_exit_s=args.idle_exit)
    storage.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
