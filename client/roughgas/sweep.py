"""What the client hands back: :class:`Sweep` (a submitted grid of jobs), :class:`Result` (one
finished job as numpy arrays), and the small numpy-friendly theory objects.

A ``Sweep`` talks to the server through its :class:`~roughgas.client.Client`.  It waits through
:class:`~roughgas.waiting.Poller` (one request per poll, at most about one a second, riding out
a restart of the server), combines the replicas of each parameter point
(:meth:`Sweep.points`, :mod:`roughgas.analysis`), plots them (:meth:`Sweep.plot`) and exports
them (:meth:`Sweep.curves`, :meth:`Sweep.to_xarray`, :meth:`Sweep.to_parquet`,
:meth:`Sweep.to_netcdf`; :mod:`roughgas.export`).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Iterator

from .defaults import DEFAULT_THEORY, THEORIES
from .encoding import decode
from .errors import TheoryUnavailableError
from .models import CurveOut, JobOut, JobPage, SweepOut, grid_axes
from .waiting import Poller, ProgressBar

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np
    import pandas
    import xarray
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from .analysis import BoltzmannCurve, Point
    from .client import Client

__all__ = ["Sweep", "Result", "ROW_COLUMNS", "rows_frame", "TheoryCurve", "Histogram", "Snapshot", "Critical", "Asymptote",
           "PhaseDiagram", "FINISHED_STATES"]

FINISHED_STATES = ("done", "failed", "cancelled")
GRID_AXES = tuple(grid_axes())


def _array(values: Any) -> np.ndarray:
    """Floats of a response model (already decoded by ``models.Float``) as a float array.
    numpy is imported here, where the first array is made, not with the module: listings,
    tables and submitting need none (nor does the ``roughgas`` command for them)."""
    import numpy as np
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
        import numpy as np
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
        self._boltzmann: BoltzmannCurve | None = None  # of _curve, built at the first use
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
        """Re-read the job from the server (state, progress, summary; its curve and
        Boltzmann reference at the next use)."""
        self.job = self._client.job(self.id)
        self._curve = self._boltzmann = None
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

    def theory(self, name: str = DEFAULT_THEORY) -> TheoryCurve:
        """The theory ``name`` ("consistent", the default, or "paper") on this job's tau grid.

        Raises TheoryUnavailableError when the server could not compute it for these
        parameters (e.g. cohesion > 0, or the paper's theory with beta_min > -1)."""
        if name not in THEORIES:
            raise ValueError(f'theory must be "consistent" or "paper", got {name!r}')
        pair = self.curve.theory.get(name)
        if pair is None or pair.error is not None or pair.T is None or pair.R is None:
            reason = pair.error if pair is not None and pair.error else "not computed"
            raise TheoryUnavailableError(f"theory {name!r} for job {self.id}: {reason}")
        return TheoryCurve(name, self.tau, _array(pair.T), _array(pair.R))

    @property
    def boltzmann(self) -> BoltzmannCurve | None:
        """The Boltzmann-level (DSMC) reference on this job's tau grid, with the split of its
        deviation from theory (``.split``), as numpy arrays; None for a DSMC job and while no
        done DSMC job of its collision rule exists (:meth:`request_boltzmann` queues one).
        The server computes it when the curve is read: :meth:`refresh` and read again once
        a requested reference is done."""
        from .analysis import BoltzmannCurve
        b = self.curve.boltzmann
        if b is not None and self._boltzmann is None:
            self._boltzmann = BoltzmannCurve(_array(b.tau), _array(b.T), _array(b.R),
                                             _array(b.T_se), _array(b.R_se), b.replicas,
                                             tuple(b.job_ids), decode(b.split.model_dump()))
        return None if b is None else self._boltzmann

    @property
    def boltzmann_split(self) -> dict[str, Any] | None:
        """The split of the deviation from each theory (``["theory"][name][q]`` with
        "closure" = DSMC/theory - 1, "spatial" = simulation/DSMC - 1 and "total", each
        {"final", "max_abs"}; ``["spatial"]`` the same whatever the theory, with the DSMC
        mean's relative standard error); None without a reference."""
        b = self.boltzmann
        return None if b is None else dict(b.split)

    def request_boltzmann(self, n_particles: int | None = None,
                          replicas: int | None = None) -> "Sweep":
        """Queue the DSMC reference of this job (``Client.request_boltzmann``): a sweep of its
        own, returned; the same request again returns the same sweep."""
        return self._client.request_boltzmann(self.id, n_particles=n_particles,
                                              replicas=replicas)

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
        return [Snapshot(float(s.tau), _array(s.v).reshape(-1, 3), _array(s.w).reshape(-1, 3))
                for s in out.snapshots]

    def theory_summary(self, name: str = DEFAULT_THEORY) -> dict[str, Any]:
        """The server's summary of theory ``name`` ("consistent" by default, or "paper"):
        phase, asymptotic ratio, ``agrees``, deviations; {} when the job has no summary.
        Picked client-side, whatever the server's own default."""
        if name not in THEORIES:
            raise ValueError(f'theory must be "consistent" or "paper", got {name!r}')
        return dict(((self.summary or {}).get("theory") or {}).get(name) or {})

    def plot(self, ax: "Axes | None" = None, theories: tuple[str, ...] = ("paper",
                                                                          "consistent"),
             title: str | None = None, theory: str = DEFAULT_THEORY,
             residual_ax: "Axes | None" = None) -> "Axes":
        """Simulation T and R (markers) against both theories (lines, above the markers) on
        log-log axes, and (in a new figure, or on ``residual_ax``) simulation/theory - 1
        against ``theory`` (consistent by default); returns the curve Axes.  Needs matplotlib
        (``pip install 'roughgas[plot]'``)."""
        from .plotting import plot_result
        return plot_result(self, ax=ax, theories=theories, title=title, theory=theory,
                           residual_ax=residual_ax)

    @property
    def sweep(self) -> int | None:
        """The first sweep that asked for this job (``job.sweep_ids`` has every one)."""
        return min(self.job.sweep_ids, default=None)

    def row(self) -> dict[str, Any]:
        """The job as one flat dict (the row of ``Sweep.to_dataframe`` and
        ``Client.to_dataframe``): job_id, sweep, sweep_ids, state, seed, kernel_version, the
        scalar parameters, tau_reached, the summary with nested keys joined by dots, and
        error if it failed."""
        row: dict[str, Any] = {"job_id": self.id, "sweep": self.sweep,
                               "sweep_ids": list(self.job.sweep_ids), "state": self.state,
                               "seed": self.seed, "kernel_version": self.job.kernel_version}
        for k, v in self.params.items():
            if not isinstance(v, (list, dict)):
                row[k] = v
        row["tau_reached"] = float(self.job.progress.tau)
        _flatten(self.summary or {}, "", row)
        if self.error is not None:
            row["error"] = self.error
        return row

    def curves(self) -> "pandas.DataFrame":
        """This job's curve in the long format of :meth:`Sweep.curves` (one row per tau: its
        first sweep as ``sweep_id``, point and replica 0; the columns:
        ``roughgas.export.LONG_COLUMNS``; ``pip install 'roughgas[pandas]'``)."""
        from .export import curves_frame
        return curves_frame(self.sweep or 0, points_of([self]),
                            {self.id: self.job.kernel_version})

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
        self._done: dict[int, Result] = {}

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

    def refresh(self, retries: int | None = None) -> SweepOut:
        """Re-read the sweep from the server (``retries``: the transport's retries for this
        request, default the client's)."""
        self.status = self._client._get_sweep(self.id, retries=retries)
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
             poll_interval: float = 1.0, max_interval: float = 10.0) -> "Sweep":
        """Block until every job has finished (done, failed or cancelled); returns ``self``.

        progress: a tqdm bar on stderr: jobs done of the total, the sweep's progress (tau
            reached of tau_max, log scale) and the time left (``pip install
            'roughgas[progress]'``; without tqdm, text lines).
        timeout: seconds (None: no limit).  A server that stops answering meanwhile (a
            restart) is said once, and waited for, until the timeout; then
            :class:`roughgas.TimeoutError` (the sweep goes on on the server).
        poll_interval, max_interval: one request per poll, from every ``poll_interval``
            seconds, slowing down to ``max_interval`` while nothing changes.
        """
        bar = ProgressBar(self) if progress else None
        poller = Poller(self, timeout, poll_interval, max_interval,
                        say=bar.say if bar is not None else None)
        try:
            for status in poller:
                if bar is not None:
                    bar.update(status)
        finally:
            if bar is not None:
                bar.close()
        return self

    def as_completed(self, timeout: float | None = None, *, include_failed: bool = False,
                     poll_interval: float = 1.0, max_interval: float = 10.0
                     ) -> Iterator[Result]:
        """Yield a :class:`Result` for each job as it finishes (in finishing order as seen by
        polling).  Failed and cancelled jobs are skipped unless ``include_failed`` (their
        ``Result.ok`` is False and ``Result.error`` says why)."""
        states = FINISHED_STATES if include_failed else ("done",)
        seen: set[int] = set()
        finished_before = -1
        for status in Poller(self, timeout, poll_interval, max_interval):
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
        ``wait=False``).  A done job's Result (and so its curve) is fetched once per Sweep."""
        if wait:
            self.wait(progress=progress, timeout=timeout)
        out = []
        for j in self.jobs(state="done"):
            if j.id not in self._done:
                self._done[j.id] = Result(self._client, j)
            out.append(self._done[j.id])
        return out

    # -- analysis ----------------------------------------------------------------------------
    def points(self) -> list[Point]:
        """The done jobs grouped by parameter point (equal values of the grid axes), in the
        sweep's order, each a :class:`roughgas.analysis.Point`: its replicas on their common
        tau grid (mean, standard error and range of T, R and R/T; the deviation from either
        theory).  Does not wait: call :meth:`wait` first for the whole sweep."""
        return points_of(self.results(wait=False))

    def plot(self, path: str | None = None, theory: str = DEFAULT_THEORY, band: str = "se",
             title: str | None = None, ncols: int | None = None, dpi: int = 120) -> "Figure":
        """Every parameter point in its own panel: the replica mean of T and R with its band
        (``band``: "se" mean -+ standard error, "2se", or "range" min..max), both theories
        above it, and under it the residual simulation/``theory`` - 1 with its band
        (``theory``: "consistent" by default, or "paper"); log-log.  A point with a
        Boltzmann-level reference has its DSMC curve too, and its closure part in the residual
        panel; a DSMC point that is the reference of a point shown is drawn there, not in a
        panel of its own.  Returns the matplotlib
        Figure, saved to ``path`` (format from the suffix) without pyplot when given."""
        from .plotting import plot_sweep
        if title is None:
            title = f"sweep {self.id}" + (f" '{self.label}'" if self.label else "")
        return plot_sweep(without_references(self.points()), theory=theory, band=band,
                          title=title, ncols=ncols, path=path, dpi=dpi)

    # -- data out ----------------------------------------------------------------------------
    def _export_parts(self) -> tuple[list[Point], list[Result], dict[str, Any]]:
        from .export import provenance
        results = self.results(wait=False)
        points = points_of(results)
        return points, results, provenance(self, points, results)

    def provenance(self) -> dict[str, Any]:
        """What every export carries: versions (client, server, kernel and build), the server's
        URL, the sweep, and per job its seed, parameters and times (``roughgas.export``)."""
        return self._export_parts()[2]

    def curves(self) -> "pandas.DataFrame":
        """The done jobs' curves in long format, one row per job and tau (the columns:
        ``roughgas.export.LONG_COLUMNS``), the provenance in ``.attrs["roughgas"]``
        (``pip install 'roughgas[pandas]'``)."""
        from .export import curves_frame
        points, results, prov = self._export_parts()
        frame = curves_frame(self.id, points, {r.id: r.job.kernel_version for r in results})
        frame.attrs["roughgas"] = prov
        return frame

    def to_xarray(self) -> "xarray.Dataset":
        """The done jobs' curves as an xarray Dataset with dimensions (point, replica, tau),
        the grid axes as coordinates along ``point``, the provenance as attributes
        (``pip install 'roughgas[xarray]'``)."""
        from .export import to_dataset
        points, results, prov = self._export_parts()
        return to_dataset(points, results, prov)

    def to_parquet(self, path: str | Path) -> Path:
        """Write :meth:`curves` to a Parquet file, the provenance as JSON in its schema
        metadata (key "roughgas"; ``roughgas.export.read_provenance`` reads it back)."""
        from .export import to_parquet
        frame = self.curves()
        return to_parquet(frame, frame.attrs["roughgas"], path)

    def to_netcdf(self, path: str | Path, engine: str | None = None) -> Path:
        """Write :meth:`to_xarray` to a NetCDF-4 (HDF5) file through h5netcdf or netCDF4; the
        provenance in its attributes."""
        from .export import to_netcdf
        return to_netcdf(self.to_xarray(), path, engine=engine)

    # -- tables ------------------------------------------------------------------------------
    def table(self) -> list[dict[str, Any]]:
        """One flat dict per job (any state): job_id, state, seed, the scalar parameters, and
        the summary with nested keys joined by dots (``final.T``, ``theory.paper.phase``...)."""
        return [Result(self._client, j).row() for j in self.jobs()]

    def to_dataframe(self) -> "pandas.DataFrame":
        """:meth:`table` as a pandas DataFrame indexed by job_id (the columns of
        :meth:`Result.row`; ``pip install 'roughgas[pandas]'``)."""
        return rows_frame(self.table(), "Sweep.to_dataframe()")

    def __repr__(self) -> str:
        c = self.status.counts
        extra = (f", {self.jobs_new} new, {self.jobs_reused} reused"
                 if self.jobs_new is not None else "")
        return (f"<Sweep {self.id} {self.state}: {c.done}/{self.n_jobs} done{extra}>")


#: the first columns of a job's row (Result.row), before the parameters
ROW_COLUMNS = ("job_id", "sweep", "sweep_ids", "state", "seed", "kernel_version")


def rows_frame(rows: Iterable[dict[str, Any]], what: str) -> "pandas.DataFrame":
    """Rows of :meth:`Result.row` as a DataFrame indexed by job_id (with the ROW_COLUMNS when
    there are no rows); ``what`` names the caller in the ImportError without pandas."""
    try:
        import pandas as pd
    except ImportError as exc:
        raise ImportError(f"{what} needs pandas: pip install 'roughgas[pandas]'") from exc
    rows = list(rows)
    frame = pd.DataFrame(rows) if rows else pd.DataFrame(columns=list(ROW_COLUMNS))
    return frame.set_index("job_id")


def without_references(points: list[Point]) -> list[Point]:
    """The points but those whose jobs are all the Boltzmann reference of another point."""
    referenced = {i for p in points if p.boltzmann is not None for i in p.boltzmann.job_ids}
    return [p for p in points if not set(p.job_ids) <= referenced]


def points_of(results: Iterable[Result]) -> list[Point]:
    """Done results grouped by parameter point (the grid axes), in their order; the replicas
    of a point must share one tau grid."""
    groups: dict[tuple, list[Result]] = {}
    for r in results:
        params = r.params
        groups.setdefault(tuple(repr(params.get(a)) for a in GRID_AXES), []).append(r)
    return [_point(replicas) for replicas in groups.values()]


def _point(replicas: list[Result]) -> Point:
    from .analysis import Point
    first = replicas[0]
    theories: dict[str, dict[str, np.ndarray]] = {}
    errors: dict[str, str] = {}
    for name in THEORIES:
        try:
            curve = first.theory(name)
        except TheoryUnavailableError as exc:
            errors[name] = str(exc)
        else:
            theories[name] = {"T": curve.T, "R": curve.R}
    params = {k: v for k, v in first.params.items() if not isinstance(v, (list, dict))}
    return Point.from_replicas(params, [r.tau for r in replicas], [r.T for r in replicas],
                               [r.R for r in replicas], theories, errors,
                               [r.id for r in replicas], [r.seed for r in replicas],
                               first.boltzmann)
