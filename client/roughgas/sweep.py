"""What the client hands back: :class:`Sweep` (a submitted grid of jobs), :class:`Result` (one
finished job as numpy arrays), and the small numpy-friendly theory objects.

A ``Sweep`` talks to the server through its :class:`~roughgas.client.Client`; it polls with a
growing interval (``poll_interval`` doubling by 1.5 up to ``max_interval``, back to the start
whenever something changed), so a long sweep costs a request every few seconds.
"""
from __future__ import annotations

import sys
import time
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Iterator

import numpy as np

from .encoding import decode
from .errors import TheoryUnavailableError, TimeoutError
from .models import CurveOut, JobOut, JobPage, SweepOut

if TYPE_CHECKING:  # pragma: no cover
    import pandas
    from matplotlib.axes import Axes

    from .client import Client

__all__ = ["Sweep", "Result", "TheoryCurve", "Histogram", "Snapshot", "Critical", "Asymptote",
           "PhaseDiagram", "FINISHED_STATES"]

FINISHED_STATES = ("done", "failed", "cancelled")


def _array(values: Any) -> np.ndarray:
    """Floats of a response model (already decoded by ``models.Float``) as a float array."""
    return np.asarray(values, dtype=float)


# ------------------------------------------------------------------------- theory objects
@dataclass(frozen=True)
class TheoryCurve:
    """T(tau) and R(tau) of one theory ("paper" or "consistent") as float arrays."""
    theory: str
    tau: np.ndarray
    T: np.ndarray
    R: np.ndarray

    @property
    def ratio(self) -> np.ndarray:
        """R/T (NaN where T is 0)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.T != 0, self.R / self.T, np.nan)

    def __len__(self) -> int:
        return int(self.tau.size)


@dataclass(frozen=True)
class Critical:
    """The critical friction coefficients: rough phase for mu < mu1, smooth for mu > mu2."""
    theory: str
    eps: float
    beta0: float
    q: float
    mu1: float
    mu2: float


@dataclass(frozen=True)
class Asymptote:
    """The late-time behaviour of the theory: ``phase``, the zeros of the R/T flow, the
    asymptotic ``ratio`` R/T (None when rotation survives), and which regime is ``reached``."""
    theory: str
    phase: str
    zeros: np.ndarray
    ratio: float | None
    reached: str
    mu1: float
    mu2: float


@dataclass(frozen=True)
class PhaseDiagram:
    """mu1(eps) and mu2(eps) at fixed beta0 (the boundaries of the intermediate phase)."""
    theory: str
    beta0: float
    eps: np.ndarray
    mu1: np.ndarray
    mu2: np.ndarray


@dataclass(frozen=True)
class Histogram:
    """A histogram of ``quantity`` ("ln_w" or "v") at time ``tau``: ``len(edges) ==
    len(counts) + 1``; ``excluded`` values were not finite."""
    tau: float
    quantity: str
    edges: np.ndarray
    counts: np.ndarray
    excluded: int

    @property
    def centers(self) -> np.ndarray:
        return 0.5 * (self.edges[1:] + self.edges[:-1])


@dataclass(frozen=True)
class Snapshot:
    """Velocities ``v`` and angular velocities ``w`` (shape (N, 3)) at time ``tau``."""
    tau: float
    v: np.ndarray
    w: np.ndarray


# ------------------------------------------------------------------------- results
class Result:
    """One job: its parameters and summary, and (once it is done) its curve as numpy arrays.

    The curve and histograms are fetched on first use and cached.  ``tau``, ``T``, ``R`` are the
    simulation; ``theory("paper")`` and ``theory("consistent")`` are the theories the server
    computed on the same tau grid (from T(0) = 1, R(0) = 0).  Accessing the curve of a job that
    is not done raises :class:`~roughgas.errors.ConflictError`.
    """

    def __init__(self, client: "Client", job: JobOut, curve: CurveOut | None = None):
        self._client = client
        self.job = job
        self._curve = curve
        self._histograms: list[Histogram] | None = None

    # -- identity and metadata ---------------------------------------------------------------
    @property
    def id(self) -> int:
        return self.job.id

    @property
    def state(self) -> str:
        return self.job.state

    @property
    def ok(self) -> bool:
        """True when the job is done (its curve exists)."""
        return self.job.state == "done"

    @property
    def error(self) -> str | None:
        return self.job.error

    @property
    def seed(self) -> int:
        return self.job.seed

    @property
    def params(self) -> dict[str, Any]:
        """The job's parameters (``mu`` is a float, ``math.inf`` for perfectly rough)."""
        return decode(dict(self.job.params))

    @property
    def summary(self) -> dict[str, Any] | None:
        """The server's summary (final values, late exponents, measured regime, theory)."""
        return None if self.job.summary is None else decode(self.job.summary)

    def refresh(self) -> "Result":
        """Re-read the job from the server (state, progress, summary)."""
        self.job = self._client.job(self.id)
        return self

    # -- arrays ------------------------------------------------------------------------------
    @property
    def curve(self) -> CurveOut:
        """The raw curve response (simulation and both theories on one tau grid)."""
        if self._curve is None:
            self._curve = self._client.curve(self.id)
        return self._curve

    @property
    def tau(self) -> np.ndarray:
        return _array(self.curve.tau)

    @property
    def T(self) -> np.ndarray:
        """Translational temperature T(tau) / T(0)."""
        return _array(self.curve.simulation.T)

    @property
    def R(self) -> np.ndarray:
        """Rotational temperature R(tau) / T(0)."""
        return _array(self.curve.simulation.R)

    def column(self, name: str) -> np.ndarray:
        """Any simulated column: T, R, collisions_per_particle, collisions, sliding, sticking,
        floored, tc_elastic."""
        return _array(getattr(self.curve.simulation, name))

    def theory(self, name: str = "paper") -> TheoryCurve:
        """The theory ``name`` ("paper" or "consistent") on this job's tau grid.

        Raises TheoryUnavailableError when the server could not compute it for these
        parameters (e.g. cohesion > 0, or the paper's theory with beta_min > -1)."""
        if name not in ("paper", "consistent"):
            raise ValueError(f'theory must be "paper" or "consistent", got {name!r}')
        pair = self.curve.theory.get(name)
        if pair is None or pair.error is not None or pair.T is None or pair.R is None:
            reason = pair.error if pair is not None and pair.error else "not computed"
            raise TheoryUnavailableError(f"theory {name!r} for job {self.id}: {reason}")
        return TheoryCurve(name, self.tau, _array(pair.T), _array(pair.R))

    @property
    def histograms(self) -> list[Histogram]:
        """The stored histograms (one per requested tau and quantity), as numpy arrays."""
        if self._histograms is None:
            out = self._client.histograms(self.id)
            self._histograms = [Histogram(float(h.tau), h.quantity, _array(h.edges),
                                          _array(h.counts), h.excluded) for h in out.histograms]
        return self._histograms

    def snapshots(self) -> list[Snapshot]:
        """The stored velocity snapshots (requested with ``snapshot_taus``)."""
        out = self._client.snapshots(self.id)
        return [Snapshot(float(s.tau), np.asarray(s.v, dtype=float).reshape(-1, 3),
                         np.asarray(s.w, dtype=float).reshape(-1, 3)) for s in out.snapshots]

    def plot(self, ax: "Axes | None" = None, theories: tuple[str, ...] = ("paper",
                                                                          "consistent"),
             title: str | None = None) -> "Axes":
        """Simulation T and R (markers) against the theories (lines) on log-log axes; returns
        the Axes.  Needs matplotlib (``pip install 'roughgas[plot]'``)."""
        from .plotting import plot_result
        return plot_result(self, ax=ax, theories=theories, title=title)

    def row(self) -> dict[str, Any]:
        """Parameters and summary as one flat dict (the row of ``Sweep.to_dataframe``)."""
        row: dict[str, Any] = {"job_id": self.id, "state": self.state, "seed": self.seed}
        for k, v in self.params.items():
            if not isinstance(v, (list, dict)):
                row[k] = v
        _flatten(self.summary or {}, "", row)
        if self.error is not None:
            row["error"] = self.error
        return row

    def __repr__(self) -> str:
        p = self.job.params
        keys = ("eps", "mu", "beta0", "n_particles")
        short = ", ".join(f"{k}={p[k]}" for k in keys if k in p)
        return f"<Result job {self.id} {self.state}: {short}, seed={self.seed}>"


def _flatten(d: dict[str, Any], prefix: str, out: dict[str, Any]) -> None:
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            _flatten(v, name + ".", out)
        else:
            out[name] = v


# ------------------------------------------------------------------------- sweeps
class Sweep:
    """A submitted sweep.  ``jobs_new``/``jobs_reused`` say how many of its jobs were created
    and how many were already known to the server (same parameters, seed and kernel: reused,
    not rerun); they are None for a sweep looked up with ``client.sweep(id)``."""

    def __init__(self, client: "Client", status: SweepOut, *, jobs_new: int | None = None,
                 jobs_reused: int | None = None, job_ids: list[int] | None = None):
        self._client = client
        self.status = status
        self.jobs_new = jobs_new
        self.jobs_reused = jobs_reused
        self.job_ids = list(job_ids) if job_ids is not None else None

    # -- state -------------------------------------------------------------------------------
    @property
    def id(self) -> int:
        return self.status.id

    @property
    def label(self) -> str | None:
        return self.status.label

    @property
    def state(self) -> str:
        """The state at the last refresh: queued, running, done, failed or cancelled."""
        return self.status.state

    @property
    def n_jobs(self) -> int:
        return self.status.n_jobs

    @property
    def counts(self) -> dict[str, int]:
        return self.status.counts.model_dump()

    @property
    def progress(self) -> float:
        """Fraction done at the last refresh (running jobs count by their log-time progress)."""
        return float(self.status.progress)

    @property
    def finished(self) -> bool:
        """True when no job is queued or running any more (or the sweep was cancelled)."""
        c = self.status.counts
        return self.status.state == "cancelled" or (c.queued == 0 and c.running == 0)

    def refresh(self) -> SweepOut:
        """Re-read the sweep from the server."""
        self.status = self._client._get_sweep(self.id)
        return self.status

    def jobs(self, state: str | None = None) -> list[JobOut]:
        """Every job of the sweep (all pages), optionally only those in ``state``."""
        return list(self._client.items(f"/sweeps/{self.id}/jobs", JobPage,
                                       params={"state": state}))

    def cancel(self) -> SweepOut:
        """Cancel the sweep: queued jobs never run, running ones stop at their next chunk
        (jobs another live sweep shares go on for that sweep)."""
        self.status = self._client._cancel_sweep(self.id)
        return self.status

    # -- waiting -----------------------------------------------------------------------------
    def wait(self, progress: bool = True, timeout: float | None = None, *,
             poll_interval: float = 0.2, max_interval: float = 5.0) -> "Sweep":
        """Block until every job has finished (done, failed or cancelled); returns ``self``.

        progress: a tqdm bar on stderr over the jobs, advancing with the simulated time of the
            running ones (``pip install 'roughgas[progress]'``; without tqdm, text lines).
        timeout: seconds; raises :class:`roughgas.TimeoutError` when they run out (the sweep
            goes on on the server).
        """
        bar = _ProgressBar(self) if progress else None
        try:
            for _ in self._poll(timeout, poll_interval, max_interval, bar):
                pass
        finally:
            if bar is not None:
                bar.close()
        return self

    def _poll(self, timeout: float | None, poll_interval: float, max_interval: float,
              bar: "_ProgressBar | None" = None) -> Iterator[SweepOut]:
        """Refresh until finished, sleeping with backoff; yields every new status."""
        start = time.monotonic()
        interval = poll_interval
        last: tuple | None = None
        while True:
            status = self.refresh()
            if bar is not None:
                bar.update(status)
            yield status
            if self.finished:
                return
            key = (status.counts.model_dump(), status.progress)
            interval = poll_interval if key != last else min(max_interval, interval * 1.5)
            last = key
            if timeout is not None:
                left = timeout - (time.monotonic() - start)
                if left <= 0:
                    raise TimeoutError(f"sweep {self.id} not finished after {timeout:g}s "
                                       f"({status.counts.done}/{status.n_jobs} done); it goes "
                                       "on on the server")
                interval = min(interval, left)
            time.sleep(interval)

    def as_completed(self, timeout: float | None = None, *, include_failed: bool = False,
                     poll_interval: float = 0.2, max_interval: float = 5.0) -> Iterator[Result]:
        """Yield a :class:`Result` for each job as it finishes (in finishing order as seen by
        polling).  Failed and cancelled jobs are skipped unless ``include_failed`` (their
        ``Result.ok`` is False and ``Result.error`` says why)."""
        states = FINISHED_STATES if include_failed else ("done",)
        seen: set[int] = set()
        finished_before = -1
        for status in self._poll(timeout, poll_interval, max_interval):
            c = status.counts
            finished_now = c.done + c.failed + c.cancelled
            if finished_now == finished_before:
                continue
            finished_before = finished_now
            for state in states:
                if getattr(c, state) == 0:
                    continue
                for job in self.jobs(state=state):
                    if job.id not in seen:
                        seen.add(job.id)
                        yield Result(self._client, job)

    def results(self, wait: bool = True, progress: bool = False,
                timeout: float | None = None) -> list[Result]:
        """Results of the done jobs, in the sweep's order (waits for the sweep first unless
        ``wait=False``)."""
        if wait:
            self.wait(progress=progress, timeout=timeout)
        return [Result(self._client, j) for j in self.jobs(state="done")]

    # -- tables ------------------------------------------------------------------------------
    def table(self) -> list[dict[str, Any]]:
        """One flat dict per job (any state): job_id, state, seed, the scalar parameters, and
        the summary with nested keys joined by dots (``final.T``, ``theory.paper.phase``...)."""
        return [Result(self._client, j).row() for j in self.jobs()]

    def to_dataframe(self) -> "pandas.DataFrame":
        """:meth:`table` as a pandas DataFrame indexed by job_id (``pip install
        'roughgas[pandas]'``)."""
        try:
            import pandas as pd
        except ImportError as exc:
            raise ImportError("Sweep.to_dataframe() needs pandas: pip install 'roughgas[pandas]'"
                              ) from exc
        rows = self.table()
        df = pd.DataFrame(rows)
        return df.set_index("job_id") if "job_id" in df.columns else df

    def __repr__(self) -> str:
        c = self.status.counts
        extra = (f", {self.jobs_new} new, {self.jobs_reused} reused"
                 if self.jobs_new is not None else "")
        return (f"<Sweep {self.id} {self.state}: {c.done}/{self.n_jobs} done{extra}>")


class _ProgressBar:
    """tqdm over a sweep's jobs; the fractional part is the simulated time of running jobs
    (log-time, as the server counts it).  Text lines on stderr when tqdm is missing."""

    def __init__(self, sweep: Sweep):
        self.sweep = sweep
        self.tau_max = float(sweep.status.spec.get("tau_max", 0.0) or 0.0)
        try:
            from tqdm.auto import tqdm
        except ImportError:
            warnings.warn("no progress bar: tqdm is not installed (pip install "
                          "'roughgas[progress]'); printing progress lines instead", stacklevel=3)
            self.bar = None
        else:
            self.bar = tqdm(total=sweep.n_jobs, desc=f"sweep {sweep.id}", unit="job",
                            bar_format="{l_bar}{bar}| {n:.1f}/{total_fmt} jobs "
                                       "[{elapsed}<{remaining}{postfix}]")
        self._last_line = ""

    def update(self, status: SweepOut) -> None:
        c = status.counts
        taus: list[float] = []
        if c.running:
            try:
                taus = sorted((float(j.progress.tau) for j in
                               self.sweep.jobs(state="running")), reverse=True)
            except Exception:  # the bar must never break the wait
                taus = []
        text = f"done {c.done}, running {c.running}, queued {c.queued}"
        if c.failed or c.cancelled:
            text += f", failed {c.failed}, cancelled {c.cancelled}"
        if taus:
            shown = ", ".join(f"{t:.3g}" for t in taus[:4]) + (", ..." if len(taus) > 4 else "")
            text += f" | tau {shown} of {self.tau_max:g}"
        n = round(float(status.progress) * status.n_jobs, 3)
        if self.bar is not None:
            self.bar.n = min(n, float(status.n_jobs))
            self.bar.set_postfix_str(text, refresh=False)
            self.bar.refresh()
        else:
            line = f"sweep {status.id}: {n:.1f}/{status.n_jobs} jobs, {text}"
            if line != self._last_line:
                print(line, file=sys.stderr, flush=True)
                self._last_line = line

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
