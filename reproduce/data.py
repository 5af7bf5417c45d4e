"""Stored results of the reproduction, read from the database alone.

Everything here reads through the ``Catalog`` interface of ``roughgas_service.storage`` (the
only package that speaks SQL; ``Store.open`` opens a database file read-only): the newest sweep with a given label, its done jobs, their curves, histograms and snapshots.
An event-driven (EDMD) point's Boltzmann-level reference (``Point.dsmc``, ``Point.boltzmann``)
is made of the stored DSMC jobs of the same collision rule, found by the service's own search
(``roughgas_service.boltzmann.candidates``, by the indexed reference key).
The statistics over replicas (late exponents, late ratios, deviations from theory at fixed tau)
are pure functions of those arrays; the theory is computed with ``roughgas_service.analysis`` /
``roughgas_service.theory`` on the stored tau grids.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Iterable

import numpy as np
from scipy import stats
from scipy.optimize import brentq

from roughgas_service import analysis, boltzmann
from roughgas_service.storage import Catalog, JobRecord, SQLiteStorage

POINT_KEYS = ("eps", "mu", "beta0", "beta_min", "cohesion")
#: a job stored without "method" is an event-driven one (params.LATER_DEFAULTS)
EDMD = "edmd"


def as_mu(v: Any) -> float:
    return math.inf if v in ("inf", math.inf) else float(v)


@dataclass
class Run:
    """One stored job (one replica of one parameter point)."""
    job_id: int
    seed: int
    params: dict[str, Any]
    summary: dict[str, Any]
    curves: dict[str, np.ndarray]
    created_at: float
    started_at: float | None
    finished_at: float | None
    kernel_version: str = ""
    reference_key: str = ""  # its collision rule as stored (JobRecord.reference_key)
    store: "Store" = field(repr=False, default=None)  # type: ignore[assignment]
    _shares: dict | None = field(repr=False, default=None)  # snapshot tau -> spin_shares

    @property
    def tau(self) -> np.ndarray:
        return self.curves["tau"]

    @property
    def method(self) -> str:
        return str(self.params.get("method", EDMD))

    @property
    def T(self) -> np.ndarray:
        return self.curves["T"]

    @property
    def R(self) -> np.ndarray:
        return self.curves["R"]

    def histograms(self):
        return self.store.catalog.get_histograms(self.job_id)

    def snapshots(self):
        return self.store.catalog.get_snapshots(self.job_id)

    def spinners(self, top: int, fracs: tuple[float, ...]) -> dict[float, dict[str, Any]]:
        """``spinner_counts`` of each snapshot by its tau (the snapshots read and sorted once
        per run, whatever ``top`` and ``fracs``: a DSMC snapshot of 10^6 particles is 48 MB)."""
        if self._shares is None:
            self._shares = {s.tau: spin_shares(s.w) for s in self.snapshots()}
        return {tau: shares_counts(c, top, fracs) for tau, c in self._shares.items()}


@dataclass
class Point:
    """All replicas of one parameter point of a sweep."""
    params: dict[str, Any]
    runs: list[Run]

    @property
    def eps(self) -> float:
        return float(self.params["eps"])

    @property
    def mu(self) -> float:
        return as_mu(self.params["mu"])

    @property
    def beta0(self) -> float:
        return float(self.params["beta0"])

    @property
    def beta_min(self) -> float:
        return float(self.params.get("beta_min", -1.0))

    @property
    def n(self) -> int:
        return len(self.runs)

    @property
    def method(self) -> str:
        return self.runs[0].method

    @property
    def tau(self) -> np.ndarray:
        return self.runs[0].tau

    def stack(self, name: str) -> np.ndarray:
        """(replicas, samples) array of a curve (replicas share the tau grid)."""
        return np.vstack([r.curves[name] for r in self.runs])

    @cached_property
    def dsmc(self) -> "Point | None":
        """The stored DSMC runs of this point's collision rule (any N, phi; ``Store.dsmc``)."""
        return self.runs[0].store.dsmc(self) if self.method == EDMD else None

    @cached_property
    def boltzmann(self) -> dict[str, Any] | None:
        """The DSMC reference on this point's tau grid (``boltzmann.reference``: mean and SE
        of T and R over the DSMC replicas), or None without DSMC runs."""
        d = self.dsmc
        return None if d is None else boltzmann.reference(self.tau, [r.curves for r in d.runs])

    @cached_property
    def theory(self) -> dict[str, dict[str, Any]]:
        """Both theories on this point's tau grid (analysis.theory_curves: T(0)=1, R(0)=0)."""
        return analysis.theory_curves(self.params, self.tau)

    # -- statistics over replicas -------------------------------------------------------
    def exponents(self, which: str) -> np.ndarray:
        vals = [r.summary.get("exponents", {}).get(which) for r in self.runs]
        return np.array([np.nan if v is None else float(v) for v in vals])

    def late_ratio(self) -> np.ndarray:
        """Per replica: geometric mean of R/T over the last decade of the run."""
        out = []
        for r in self.runs:
            sel = (r.tau >= r.tau.max() / 10.0) & (r.T > 0) & (r.R > 0)
            out.append(float(np.exp(np.mean(np.log(r.R[sel] / r.T[sel])))) if sel.sum() else
                       np.nan)
        return np.array(out)

    def ratio_at(self, tau: float) -> np.ndarray:
        """Per replica: R/T at tau."""
        return self.at("R", tau) / self.at("T", tau)

    def measured(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for r in self.runs:
            m = r.summary.get("measured", "undetermined")
            out[m] = out.get(m, 0) + 1
        return out

    def majority(self) -> str:
        m = self.measured()
        best = max(m.items(), key=lambda kv: kv[1])
        return best[0] if best[1] * 2 > self.n else "undetermined"

    def at(self, name: str, tau: float) -> np.ndarray:
        """Per replica: the curve at tau (the sample at tau, else log-log interpolation)."""
        return np.array([value_at(r.tau, r.curves[name], tau) for r in self.runs])

    def theory_at(self, theory: str, name: str, tau: float) -> float:
        c = self.theory.get(theory, {})
        if "error" in c:
            return math.nan
        return value_at(self.tau, c[name], tau)

    def deviation(self, theory: str, name: str, tau: float) -> np.ndarray:
        """Per replica: (simulation - theory) / theory at tau (NaN if unavailable)."""
        ref = self.theory_at(theory, name, tau)
        sim = self.at(name, tau)
        if not (ref > 0) or tau > self.tau.max():
            return np.full(sim.shape, np.nan)
        return (sim - ref) / ref

    def spinners(self, taus: Iterable[float], top: int = 5, fracs: tuple[float, ...] = ()
                 ) -> dict[float, list[dict[str, Any]]]:
        """Per snapshot time of ``taus``: ``spinner_counts`` of every replica's snapshot there
        (each replica's snapshots read once)."""
        taus = sorted(set(float(t) for t in taus))
        out: dict[float, list[dict[str, Any]]] = {t: [] for t in taus}
        for r in self.runs:
            for tau, counts in r.spinners(top, fracs).items():
                t = next((t for t in taus if math.isclose(tau, t, rel_tol=1e-9)), None)
                if t is not None:
                    out[t].append(counts)
        return out

    def asymptote(self, theory: str) -> dict[str, Any] | None:
        t = self.runs[0].summary.get("theory", {}).get(theory)
        return t if t and "error" not in t else None


#: the fractions of N at which ``spinner_counts`` samples the share of R (figure 9)
SHARE_FRACTIONS = np.logspace(-6, 0, 61)


def spin_shares(w: np.ndarray) -> np.ndarray:
    """c[k-1] = the share of the rotational energy held by the k fastest spinners, k = 1..N
    (a particle's rotational energy is proportional to |w|^2: equal masses and moments of
    inertia); NaN where no particle spins."""
    w = np.asarray(w, dtype=float)
    e = np.sort(np.einsum("ij,ij->i", w, w))[::-1]
    total = e.sum()
    return np.cumsum(e) / total if total > 0 else np.full(e.shape, np.nan)


def spinner_counts(w: np.ndarray, top: int = 5, fracs: tuple[float, ...] = ()
                   ) -> dict[str, Any]:
    """The fast spinners of one snapshot of angular velocities ``w`` (N, 3): "top", the share
    of R held by the ``top`` fastest; "frac", {f: share held by the round(f N) fastest};
    "half", how many particles hold half of R (the fewest whose share reaches 1/2);
    "curve", the share held by the top fraction SHARE_FRACTIONS of N (NaN below 1/N)."""
    return shares_counts(spin_shares(w), top, fracs)


def shares_counts(c: np.ndarray, top: int = 5, fracs: tuple[float, ...] = ()
                  ) -> dict[str, Any]:
    """spinner_counts from the snapshot's spin_shares ``c``."""
    n = c.size
    k = np.ceil(SHARE_FRACTIONS * n - 1e-9).astype(int)
    return {"n": n, "top": float(c[min(top, n) - 1]),
            "frac": {f: float(c[max(1, round(f * n)) - 1]) for f in fracs},
            "half": int(np.searchsorted(c, 0.5) + 1) if np.isfinite(c[-1]) else 0,
            "curve": np.where(SHARE_FRACTIONS * n >= 1 - 1e-9, c[np.clip(k, 1, n) - 1],
                              np.nan)}


def gauss_share(f: float) -> float:
    """Share of <w^2> held by the top fraction f of a Maxwell (chi^2_3) sample."""
    return float(stats.chi2.sf(stats.chi2.ppf(1 - f, 3), 5))


def gauss_half(n: int) -> float:
    """Particles holding half of <w^2> for a Maxwell (chi^2_3) sample of n: top fraction f
    with P(chi^2_5 > chi^2_3 quantile(1 - f)) = 1/2."""
    f = brentq(lambda x: stats.chi2.sf(stats.chi2.ppf(1 - x, 3), 5) - 0.5, 1e-6, 0.999)
    return f * n


def value_at(tau: np.ndarray, y: np.ndarray, t: float) -> float:
    tau, y = np.asarray(tau, float), np.asarray(y, float)
    hit = np.isclose(tau, t, rtol=1e-9, atol=0.0)
    if hit.any():
        return float(y[np.argmax(hit)])
    if t < tau[1] or t > tau[-1]:
        return math.nan
    ok = (tau > 0) & (y > 0)
    if ok.sum() < 2:
        return float(np.interp(t, tau, y))
    return float(np.exp(np.interp(math.log(t), np.log(tau[ok]), np.log(y[ok]))))


def mean_std(a: Iterable[float]) -> tuple[float, float, int]:
    a = np.asarray(list(a), dtype=float)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return math.nan, math.nan, 0
    return float(a.mean()), float(a.std(ddof=1)) if a.size > 1 else 0.0, int(a.size)


@dataclass
class SweepData:
    label: str
    sweep_id: int
    spec: dict[str, Any]
    n_jobs: int
    counts: dict[str, int]
    points: list[Point]

    def point(self, **where: float) -> Point:
        for p in self.points:
            if all(_same(as_mu(p.params[k]), as_mu(v)) for k, v in where.items()):
                return p
        raise KeyError(f"no point {where} in sweep {self.label}")


def _same(a: float, b: float) -> bool:
    return a == b or math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-15)


class Store:
    """The reproduction's view of a catalogue: sweeps by label, their done jobs by point."""

    def __init__(self, catalog: Catalog):
        self.catalog = catalog
        self._sweeps = None
        self._dsmc: dict[str, list[Run]] = {}  # reference_key -> its DSMC runs

    @classmethod
    def open(cls, db: str) -> "Store":
        """The Store of a database file, opened read-only."""
        return cls(SQLiteStorage(db, read_only=True))

    def close(self) -> None:
        self.catalog.close()

    def sweeps(self):
        if self._sweeps is None:
            items, total = self.catalog.list_sweeps(limit=100_000)
            self._sweeps = items
        return self._sweeps

    def _run(self, job: JobRecord, curves: dict[str, np.ndarray]) -> Run:
        """The Run of a stored job record and its curves."""
        return Run(job_id=job.id, seed=job.seed, params=job.params, summary=job.summary or {},
                   curves=curves, created_at=job.created_at, started_at=job.started_at,
                   finished_at=job.finished_at, kernel_version=job.kernel_version,
                   reference_key=job.reference_key, store=self)

    def _runs(self, sweep_id: int) -> list[Run]:
        jobs, _ = self.catalog.list_sweep_jobs(sweep_id, state="done", limit=1_000_000)
        stored = self.catalog.get_curves([j.id for j in jobs])
        return [self._run(j, stored[j.id]) for j in jobs if j.id in stored]

    def sweep(self, label: str, method: str | None = EDMD) -> SweepData | None:
        """The newest sweep with this label and its done jobs of ``method`` (None: every
        method) grouped by parameter point (and method)."""
        cands = [s for s in self.sweeps() if s.spec.get("label") == label]
        if not cands:
            return None
        s = max(cands, key=lambda x: x.id)
        groups: dict[tuple, list[Run]] = {}
        for r in self._runs(s.id):
            if method is None or r.method == method:
                key = tuple(str(r.params.get(k)) for k in POINT_KEYS) + (r.method,)
                groups.setdefault(key, []).append(r)
        points = [Point(runs[0].params, runs) for runs in groups.values()]
        return SweepData(label=label, sweep_id=s.id, spec=s.spec, n_jobs=s.n_jobs,
                         counts=dict(s.counts), points=points)

    def dsmc(self, point: Point, n_particles: int | None = None) -> Point | None:
        """The DSMC reference of ``point`` as one Point: of the done DSMC jobs of its collision
        rule (``boltzmann.candidates``, the search of the API's boltzmann block), the
        ``boltzmann.preferred`` ones (those that reach the end of ``point``'s run if any do,
        and of these the ones with the largest N); with ``n_particles``, those of that N alone
        (figure 9: DSMC at the event-driven N).  None without such jobs."""
        key = point.runs[0].reference_key  # as stored with the job
        if key not in self._dsmc:  # each collision rule searched and read once
            self._dsmc[key] = [self._run(j, c) for j, c in
                               boltzmann.candidates(self.catalog, key, None)]
        runs = [r for r in self._dsmc[key]
                if n_particles is None or int(r.params["n_particles"]) == n_particles]
        chosen = boltzmann.preferred([(r.params, r.curves) for r in runs], point.tau.max())
        if not chosen:
            return None
        return Point(runs[chosen[0]].params, [runs[i] for i in chosen])
