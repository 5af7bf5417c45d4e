"""One job's run through the kernel, independent of storage: ``execute(params, seed, on_chunk)``.

The local worker (worker.py) and the Dask task (executors/task.py) both run a job through this,
so both give the same results for the same job; only ``on_chunk`` differs (the worker renews its
lease in SQLite, the task publishes its progress to the dispatcher and looks for a cancel).

1. create the Simulation without equilibrating it, and equilibrate in chunks (``equilibrate``
   with an event budget) exactly as the run goes in step 2; meanwhile a helper thread computes
   both theories' curves on the job's sample grid (they depend on nothing the run produces), or
   takes them from the cache of analysis.cached_theory_curves (replicas of a sweep share them);
2. run in chunks: one ``run_until`` per stop time (the output samples, the histogram and snapshot
   times) with an event budget adapted so that a chunk lasts at most about ``chunk_s``.  After a
   chunk (of equilibration or of the run) ``on_chunk(tau, collisions, last)`` reports the
   progress (0 during equilibration; ``last`` at the job's last stop) and may raise ``Stopped``
   to end the run there.  Stopping at a chunk never changes the trajectory (the kernel
   guarantees that sequences of budgeted calls are bit-identical), so a rerun gives the same
   curve;
3. record, at the sample times tau = 0 and ``samples`` log-spaced times from tau_min to tau_max:
   tau, T, R, collisions per particle and the cumulative collision, sliding, sticking, floored and
   t_c-elastic counts; histograms of ln|w| and |v| at ``histogram_taus``; v and w of every particle
   at ``snapshot_taus``;
4. return the curves, histograms, snapshots, both theories' curves on the same tau grid (curve
   names "theory.paper.T" etc.) and ``analysis.summarize``'s summary with a "run" entry (wall
   time, chunks, ``worker``, kernel version and build, events, max overlap).

A KernelError (bad parameters only the kernel can judge, or a kernel failure) propagates.
"""
from __future__ import annotations

import logging
import math
import time
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import ExitStack
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from . import analysis
from .binding import Simulation, kernel_build, kernel_version
from .params import kernel_kwargs
from .storage import Histogram, JobResult, Snapshot

log = logging.getLogger("roughgas.runner")

#: after a chunk: on_chunk(tau reached, collisions, whether this was the job's last stop)
OnChunk = Callable[[float, int, bool], None]


def sample_times(tau_min: float, tau_max: float, samples: int) -> np.ndarray:
    """tau = 0 followed by ``samples`` log-spaced times from tau_min to tau_max (both exact)."""
    grid = np.logspace(math.log10(tau_min), math.log10(tau_max), int(samples))
    grid[0], grid[-1] = tau_min, tau_max
    return np.concatenate([[0.0], grid])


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
    """What a job's run records: sample rows (analysis.CURVE_FIELDS) and, at the end, their
    columns as ``curves``; histograms and snapshots."""
    rows: list[tuple] = field(default_factory=list)
    curves: dict[str, np.ndarray] = field(default_factory=dict)
    histograms: list[Histogram] = field(default_factory=list)
    snapshots: list[Snapshot] = field(default_factory=list)


def execute(params: dict[str, Any], seed: int, on_chunk: OnChunk, *, chunk_s: float = 0.5,
            worker: str = "", initial_budget: int = 50_000, min_budget: int = 2_000,
            theory_pool: ThreadPoolExecutor | None = None) -> JobResult:
    """Run a job (its decoded parameters and seed) to the end and return its results.

    ``on_chunk`` is called after every kernel call (see the module docstring); ``worker`` is
    the summary's "run.worker"; ``initial_budget`` and ``min_budget`` the event budget of the
    first kernel call and the least one; ``theory_pool`` a thread for the theory curves (a
    one-thread pool of this call's own when None)."""
    t_start = time.perf_counter()
    plan = Plan.of(params)
    grid = np.array([t for t in plan.stops if "sample" in plan.roles[t]], dtype=np.float64)
    with ExitStack() as stack:
        pool = theory_pool or stack.enter_context(ThreadPoolExecutor(max_workers=1))
        theory_soon = pool.submit(analysis.cached_theory_curves, params, grid)
        chunks = Chunks(initial_budget, min_budget, chunk_s)
        with Simulation(equilibrate=False, **kernel_kwargs(params, seed)) as sim:
            _equilibrate(sim, chunks, on_chunk)
            recorded = _run(sim, plan, int(params.get("histogram_bins", 50)), chunks, on_chunk)
            final = sim.observe()
        summary = _summary(params, recorded, theory_soon)
    summary["run"] = {"wall_s": time.perf_counter() - t_start, "chunks": chunks.count,
                      "worker": worker, "kernel_version": kernel_version(),
                      "kernel_build": kernel_build(),
                      "events": final.events, "max_overlap": final.max_overlap}
    return JobResult(curves=recorded.curves, histograms=recorded.histograms,
                     snapshots=recorded.snapshots, summary=summary)


def _equilibrate(sim: Simulation, chunks: Chunks, on_chunk: OnChunk) -> None:
    """The equilibration in event-budget chunks, reporting progress 0 between them: a cancel or
    SIGTERM is honoured within a chunk."""
    while True:
        t0 = time.perf_counter()
        done = sim.equilibrate(max_events=chunks.budget)
        chunks.adapt(sim.last_budget.events, time.perf_counter() - t0)
        on_chunk(0.0, 0, False)
        if done:
            return


def _run(sim: Simulation, plan: Plan, bins: int, chunks: Chunks,
         on_chunk: OnChunk) -> Recorded:
    """From tau = 0 through every stop of the plan in budgeted chunks, recording at each."""
    recorded = Recorded()
    for stop in plan.stops:
        while True:
            t0 = time.perf_counter()
            reached = sim.run_until(stop, max_events=chunks.budget)
            chunks.adapt(sim.last_budget.events, time.perf_counter() - t0)
            last = sim.observe()
            on_chunk(last.tau, last.collisions, reached and stop == plan.stops[-1])
            if reached:
                break
        _record(sim, stop, plan.roles[stop], last, bins, recorded)
    recorded.curves = {name: np.ascontiguousarray(column) for name, column in
                       zip(analysis.CURVE_FIELDS, np.array(recorded.rows, dtype=np.float64).T)}
    return recorded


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


def _summary(params: dict[str, Any], recorded: Recorded,
             theory_soon: Future) -> dict[str, Any]:
    """analysis.summarize's summary, with both theories' curves added to the recorded ones on
    the job's tau grid ("theory.paper.T", ...); an analysis failure keeps the results."""
    curves = recorded.curves
    try:
        theory = theory_soon.result()  # on the grid of curves["tau"] (the sample stops)
        summary = analysis.summarize(curves, params, theory)
        curves.update(analysis.theory_columns(theory))
    except Exception as exc:  # keep the simulation's results even if the analysis breaks
        log.exception("summary failed")
        summary = {"error": f"summary failed: {type(exc).__name__}: {exc}"}
    return summary
