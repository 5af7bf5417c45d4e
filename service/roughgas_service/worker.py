"""``roughgas-worker``: a process that claims jobs from storage and runs them through the kernel.

Never a thread of the web server: ``roughgas-server`` starts K of these, and more can join from
other shells (``roughgas-worker --db PATH``).  One job at a time:

1. ``claim`` a queued job (with a lease of ROUGHGAS_LEASE_S seconds) for this kernel version.
   An idle worker asks ``storage.changed()`` (a lock-free read of a counter) every WAKE_S (5 ms)
   and claims when another process committed something, or every ROUGHGAS_POLL_S anyway (a
   lease may have expired without a commit);
2. create the Simulation without equilibrating it, and equilibrate in chunks (``equilibrate``
   with an event budget) exactly as the run goes in step 3; meanwhile a helper thread computes
   both theories' curves on the job's sample grid (they depend on nothing the run produces), or
   takes them from the cache of analysis.cached_theory_curves (replicas of a sweep share them);
3. run in chunks: one ``run_until`` per stop time (the output samples, the histogram and snapshot
   times) with a budget adapted so that a chunk lasts at most about ROUGHGAS_CHUNK_S (0.5 s).
   After a chunk (of equilibration or of the run) the lease is renewed with the progress (tau,
   collisions; 0 during equilibration), skipped when the last renewal is under RENEW_MIN_S
   (20 ms) old, except at the last stop; the answer tells of a cancellation ("cancelled") or a
   lost lease ("lost"), and either stops the kernel there.  SIGTERM/SIGINT also stop at the next
   chunk: the job is released unchanged to the queue and the worker exits.  Stopping at a chunk
   never changes the trajectory (the kernel guarantees that sequences of budgeted calls are
   bit-identical), so a rerun gives the same curve;
4. record, at the sample times tau = 0 and ``samples`` log-spaced times from tau_min to tau_max:
   tau, T, R, collisions per particle and the cumulative collision, sliding, sticking, floored and
   t_c-elastic counts; histograms of ln|w| and |v| at ``histogram_taus``; v and w of every particle
   at ``snapshot_taus``;
5. ``complete`` with the curves, histograms, snapshots, both theories' curves on the same tau
   grid (curve names "theory.paper.T" etc.) and ``analysis.summarize``'s summary.

Errors: a KernelError (deterministic: a rerun would fail the same way) fails the job at once with
the kernel's message; any other exception requeues it (attempts + 1, failed after 3).
"""
from __future__ import annotations

import argparse
import logging
import math
import os
import signal
import socket
import sys
import time
import traceback
import uuid
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import analysis
from .binding import PARAM_FIELDS, KernelError, Simulation, kernel_build, kernel_version
from .jobs import decode_params
from .settings import Settings, get_settings
from .storage import Histogram, JobQueue, JobRecord, JobResult, SQLiteStorage, Snapshot

log = logging.getLogger("roughgas.worker")

CURVE_FIELDS = ("tau", "T", "R", "collisions_per_particle", "collisions", "sliding", "sticking",
                "floored", "tc_elastic")
#: an idle worker asks storage.changed() this often (and claims when it says so, or every poll_s)
WAKE_S = 0.005
#: progress renewals closer together than this are skipped (not the first, not the last stop)
RENEW_MIN_S = 0.02


def sample_times(tau_min: float, tau_max: float, samples: int) -> np.ndarray:
    """tau = 0 followed by ``samples`` log-spaced times from tau_min to tau_max (both exact)."""
    grid = np.logspace(math.log10(tau_min), math.log10(tau_max), int(samples))
    grid[0], grid[-1] = tau_min, tau_max
    return np.concatenate([[0.0], grid])


def kernel_kwargs(params: dict[str, Any], seed: int) -> dict[str, Any]:
    kw = {k: params[k] for k in PARAM_FIELDS if k in params}
    kw["seed"] = int(seed)
    return kw


class Stopped(Exception):
    """The job must stop here: ``reason`` is "cancelled", "lost" or "shutdown"."""

    def __init__(self, reason: str):
        self.reason = reason
        super().__init__(reason)


@dataclass
class Plan:
    """Stop times of a job and what to record at each."""
    stops: list[float]
    roles: dict[float, set[str]] = field(default_factory=dict)

    @classmethod
    def of(cls, p: dict[str, Any]) -> "Plan":
        roles: dict[float, set[str]] = {}
        for t in sample_times(p["tau_min"], p["tau_max"], p["samples"]):
            roles.setdefault(float(t), set()).add("sample")
        for t in p.get("histogram_taus") or []:
            roles.setdefault(float(t), set()).add("histogram")
        for t in p.get("snapshot_taus") or []:
            roles.setdefault(float(t), set()).add("snapshot")
        return cls(stops=sorted(roles), roles=roles)


class Chunks:
    """The event budgets of a job's kernel calls, adapted after each call so that one lasts
    about 0.8 chunk_s: ``budget`` events now, never below ``minimum``; ``count`` calls so far."""

    def __init__(self, initial: int, minimum: int, target_s: float):
        self.budget, self.minimum, self.target_s = int(initial), int(minimum), float(target_s)
        self.count = 0

    def adapt(self, ran: int, elapsed: float) -> None:
        """After a call that processed ``ran`` events in ``elapsed`` seconds."""
        self.count += 1
        if ran > 0 and elapsed > 1e-4:
            self.budget = int(min(1e12, max(self.minimum, 0.8 * self.target_s * ran / elapsed)))


@dataclass
class Recorded:
    """What a job's run records: sample rows (CURVE_FIELDS) and, at the end, their columns as
    ``curves``; histograms and snapshots."""
    rows: list[tuple] = field(default_factory=list)
    curves: dict[str, np.ndarray] = field(default_factory=dict)
    histograms: list[Histogram] = field(default_factory=list)
    snapshots: list[Snapshot] = field(default_factory=list)


class Worker:
    """Claims and runs jobs from ``storage`` until told to stop."""

    def __init__(self, storage: JobQueue, settings: Settings | None = None,
                 worker_id: str | None = None, initial_budget: int = 50_000,
                 min_budget: int = 2_000):
        """``initial_budget`` and ``min_budget``: the event budget of a job's first kernel call,
        and the least one (the budget adapts to about 0.8 chunk_s per call, Chunks)."""
        self.storage = storage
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
        t_start = time.perf_counter()
        params = decode_params(job.params)
        plan = Plan.of(params)
        grid = np.array([t for t in plan.stops if "sample" in plan.roles[t]], dtype=np.float64)
        theory_soon = self._theory_pool.submit(analysis.cached_theory_curves, params, grid)
        chunks = Chunks(self.initial_budget, self.min_budget, self.settings.chunk_s)
        with Simulation(equilibrate=False, **kernel_kwargs(params, job.seed)) as sim:
            self._renew(job.id, 0.0, 0)
            self._equilibrate(sim, job, chunks)
            recorded = self._run(sim, job, plan, int(params.get("histogram_bins", 50)), chunks)
            final = sim.observe()
        summary = self._summary(job, params, recorded, theory_soon)
        summary["run"] = {"wall_s": time.perf_counter() - t_start, "chunks": chunks.count,
                          "worker": self.id, "kernel_version": self.kernel_version,
                          "kernel_build": kernel_build(),
                          "events": final.events, "max_overlap": final.max_overlap}
        return JobResult(curves=recorded.curves, histograms=recorded.histograms,
                         snapshots=recorded.snapshots, summary=summary)

    def _equilibrate(self, sim: Simulation, job: JobRecord, chunks: Chunks) -> None:
        """The equilibration in event-budget chunks, renewing the lease (progress 0) between
        them: a cancel or SIGTERM is honoured within a chunk."""
        while True:
            t0 = time.perf_counter()
            done = sim.equilibrate(max_events=chunks.budget)
            chunks.adapt(sim.last_budget.events, time.perf_counter() - t0)
            self._progress(job.id, 0.0, 0, last=False)
            if done:
                return

    def _run(self, sim: Simulation, job: JobRecord, plan: Plan, bins: int,
             chunks: Chunks) -> Recorded:
        """From tau = 0 through every stop of the plan in budgeted chunks, recording at each."""
        recorded = Recorded()
        for stop in plan.stops:
            while True:
                t0 = time.perf_counter()
                reached = sim.run_until(stop, max_events=chunks.budget)
                chunks.adapt(sim.last_budget.events, time.perf_counter() - t0)
                last = sim.observe()
                self._progress(job.id, last.tau, last.collisions,
                               reached and stop == plan.stops[-1])
                if reached:
                    break
            self._record(sim, stop, plan.roles[stop], last, bins, recorded)
        recorded.curves = {name: np.ascontiguousarray(column) for name, column in
                           zip(CURVE_FIELDS, np.array(recorded.rows, dtype=np.float64).T)}
        return recorded

    @staticmethod
    def _record(sim: Simulation, stop: float, roles: set[str], last: Any, bins: int,
                recorded: Recorded) -> None:
        """What the plan asks for at ``stop``: a sample row, histograms, a snapshot."""
        if "sample" in roles:
            recorded.rows.append((stop, last.T, last.R, last.collisions_per_particle,
                                  last.collisions, last.sliding, last.sticking, last.floored,
                                  last.tc_elastic))
        if roles & {"histogram", "snapshot"}:
            _, v, w = sim.state()
            if "histogram" in roles:
                for name, fn in (("ln_w", analysis.ln_abs_w_histogram),
                                 ("v", analysis.speed_histogram)):
                    edges, counts, excluded = fn(w if name == "ln_w" else v, bins)
                    recorded.histograms.append(Histogram(stop, name, edges, counts, excluded))
            if "snapshot" in roles:
                recorded.snapshots.append(Snapshot(stop, v, w))

    # -- theory ---------------------------------------------------------------------------
    @staticmethod
    def _summary(job: JobRecord, params: dict[str, Any], recorded: Recorded,
                 theory_soon: Future) -> dict[str, Any]:
        """analysis.summarize's summary, with both theories' curves added to the recorded ones
        on the job's tau grid ("theory.paper.T", ...); an analysis failure keeps the results."""
        curves = recorded.curves
        try:
            theory = theory_soon.result()  # on the grid of curves["tau"] (the sample stops)
            summary = analysis.summarize(curves, params, theory)
            for name, entry in theory.items():
                for k in ("T", "R"):
                    if k in entry:
                        curves[f"theory.{name}.{k}"] = np.array(entry[k], dtype=np.float64)
        except Exception as exc:  # keep the simulation's results even if the analysis breaks
            log.exception("job %d: summary failed", job.id)
            summary = {"error": f"summary failed: {type(exc).__name__}: {exc}"}
        return summary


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
    storage = SQLiteStorage(settings.db, busy_timeout_s=settings.busy_timeout_s)
    worker = Worker(storage, settings, args.id)

    def stop(signum, frame):  # noqa: ARG001
        worker.stop_requested = True

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    parent = os.environ.get("ROUGHGAS_PARENT_PID")
    if parent:  # started by roughgas-server: stop when it dies, however it dies
        from .server import die_with_parent
        die_with_parent(int(parent))
    log.info("worker %s on %s (kernel %s, lease %gs)", worker.id, settings.db,
             worker.kernel_version, settings.lease_s)
    worker.run_forever(max_jobs=args.max_jobs, idle_exit_s=args.idle_exit)
    storage.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
