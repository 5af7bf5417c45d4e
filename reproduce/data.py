"""Stored results of the reproduction, read from the database alone.

Everything here reads through the ``Catalog`` interface of ``roughgas_service.storage`` (the
only package that speaks SQL; ``Store.open`` opens a database file read-only): the newest sweep with a given label, its done jobs, their curves, histograms and snapshots.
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

from roughgas_service import analysis
from roughgas_service.storage import Catalog, SQLiteStorage

POINT_KEYS = ("eps", "mu", "beta0", "beta_min", "cohesion")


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
    store: "Store" = field(repr=False, default=None)  # type: ignore[assignment]

    @property
    def tau(self) -> np.ndarray:
        return self.curves["tau"]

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
    def tau(self) -> np.ndarray:
        return self.runs[0].tau

    def stack(self, name: str) -> np.ndarray:
        """(replicas, samples) array of a curve (replicas share the tau grid)."""
        return np.vstack([r.curves[name] for r in self.runs])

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

    def asymptote(self, theory: str) -> dict[str, Any] | None:
        t = self.runs[0].summary.get("theory", {}).get(theory)
        return t if t and "error" not in t else None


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

    def sweep(self, label: str) -> SweepData | None:
        """The newest sweep with this label and its done jobs grouped by parameter point."""
        cands = [s for s in self.sweeps() if s.spec.get("label") == label]
        if not cands:
            return None
        s = max(cands, key=lambda x: x.id)
        jobs, _ = self.catalog.list_sweep_jobs(s.id, state="done", limit=1_000_000)
        groups: dict[tuple, list[Run]] = {}
        params_of: dict[tuple, dict[str, Any]] = {}
        for j in jobs:
            curves = self.catalog.get_curve(j.id)
            if curves is None:
                continue
            key = tuple(str(j.params.get(k)) for k in POINT_KEYS)
            params_of.setdefault(key, j.params)
            groups.setdefault(key, []).append(Run(
                job_id=j.id, seed=j.seed, params=j.params, summary=j.summary or {},
                curves=curves, created_at=j.created_at, started_at=j.started_at,
                finished_at=j.finished_at, kernel_version=j.kernel_version,
                store=self))
        points = [Point(params_of[k], runs) for k, runs in groups.items()]
        return SweepData(label=label, sweep_id=s.id, spec=s.spec, n_jobs=s.n_jobs,
                         counts=dict(s.counts), points=points)
