"""Replicas of one parameter point combined on their common tau grid: pure numpy, no I/O.

A sweep runs every grid point ``replicas`` times with different seeds.  :class:`Point` holds the
replicas of one point as arrays of shape (replicas, samples) and the theories on the same grid,
and combines them:

* :meth:`Point.band` of ``"T"``, ``"R"`` or ``"R/T"``: per tau the mean over the replicas, its
  standard error ``se = s / sqrt(n)`` (``s`` the sample standard deviation, ddof = 1; NaN for
  one replica), and the range (min, max).  R/T is formed per replica, then combined (the mean
  of the ratios, not the ratio of the means).
* :meth:`Point.deviation`: the relative deviation simulation/theory - 1 of every replica, then
  combined the same way.  Because the theory is one number per tau, its mean is
  mean(simulation)/theory - 1 and its standard error se(simulation)/theory.

Replicas whose value at a tau is not finite (NaN, inf) are left out at that tau; ``Band.n``
counts the ones used.

:class:`BoltzmannCurve` is the Boltzmann-level reference the server puts beside an event-driven
job's curve: the mean of the DSMC jobs of its collision rule (homogeneous Boltzmann-Enskog, the
theory's molecular chaos without its Gaussian closure) on the job's grid, with the split of the
deviation from theory, 1 + total = (1 + closure)(1 + spatial): ``closure`` = DSMC/theory - 1,
``spatial`` = simulation/DSMC - 1 (docs/DSMC.md).  The theory named by default is ``"consistent"`` (DEFAULT_THEORY): the
reproduction of the paper finds the simulations follow it where the homogeneous cooling state
holds; ``"paper"`` is one argument away.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .defaults import DEFAULT_THEORY, THEORIES

__all__ = ["Band", "Point", "BoltzmannCurve", "combine", "ratio", "relative_deviation", "QUANTITIES",
           "THEORIES", "DEFAULT_THEORY", "QUANTITY_LABELS", "column_name"]

#: the combined quantities
QUANTITIES = ("T", "R", "R/T")
#: what the quantities are (axis labels, data-set attributes)
QUANTITY_LABELS = {
    "tau": "reduced time tau (collisions per particle scale: tau = 1 is about one collision "
           "per particle at the start)",
    "T": "T = T_tr / T_tr(0), translational temperature over its initial value",
    "R": "R = T_rot / T_tr(0), rotational temperature over the initial translational one",
    "R/T": "R/T = T_rot / T_tr",
}


def column_name(quantity: str) -> str:
    """The name of a quantity as a column or variable: "R/T" -> "R_over_T"."""
    return quantity.replace("/", "_over_")


@dataclass(frozen=True)
class Band:
    """Per tau: ``mean``, standard error ``se``, range ``lo``..``hi`` over ``n`` replicas."""
    mean: np.ndarray
    se: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    n: np.ndarray

    def interval(self, kind: str = "se") -> tuple[np.ndarray, np.ndarray]:
        """The band's edges: mean -+ se (``"se"``), mean -+ 2 se (``"2se"``) or the range
        (``"range"``).  Where the standard error is undefined (one replica) the edges are the
        mean itself."""
        if kind == "range":
            return self.lo, self.hi
        if kind not in ("se", "2se"):
            raise ValueError(f'band must be "se", "2se" or "range", got {kind!r}')
        width = np.nan_to_num(self.se, nan=0.0) * (2.0 if kind == "2se" else 1.0)
        return self.mean - width, self.mean + width


def combine(samples: np.ndarray) -> Band:
    """Combine replicas: ``samples`` of shape (replicas, n_tau) -> a :class:`Band` over the
    first axis (non-finite values left out; all-missing columns give NaN)."""
    a = np.asarray(samples, dtype=float)
    if a.ndim != 2:
        raise ValueError(f"samples must have shape (replicas, n_tau), got {a.shape}")
    ok = np.isfinite(a)
    n = ok.sum(axis=0)
    masked = np.where(ok, a, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(n > 0, masked.sum(axis=0) / np.maximum(n, 1), np.nan)
        squares = np.where(ok, (a - mean) ** 2, 0.0).sum(axis=0)
        sd = np.where(n > 1, np.sqrt(squares / np.maximum(n - 1, 1)), np.nan)
        se = sd / np.sqrt(n)
    lo = np.where(n > 0, np.where(ok, a, np.inf).min(axis=0), np.nan)
    hi = np.where(n > 0, np.where(ok, a, -np.inf).max(axis=0), np.nan)
    return Band(mean=mean, se=se, lo=lo, hi=hi, n=n)


def ratio(R: np.ndarray, T: np.ndarray) -> np.ndarray:
    """R/T elementwise, NaN where T is not positive."""
    R, T = np.asarray(R, dtype=float), np.asarray(T, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(T > 0, R / np.where(T > 0, T, 1.0), np.nan)


def relative_deviation(simulation: np.ndarray, theory: np.ndarray) -> np.ndarray:
    """simulation/theory - 1 (broadcast: replicas x tau against tau), NaN where the theory is
    not positive or not finite."""
    sim, ref = np.asarray(simulation, dtype=float), np.asarray(theory, dtype=float)
    good = np.isfinite(ref) & (ref > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(good, sim / np.where(good, ref, 1.0) - 1.0, np.nan)


def _check_quantity(quantity: str) -> None:
    if quantity not in QUANTITIES:
        raise ValueError(f"quantity must be one of {', '.join(QUANTITIES)}, got {quantity!r}")


def _check_theory(theory: str) -> None:
    if theory not in THEORIES:
        raise ValueError(f'theory must be "consistent" or "paper", got {theory!r}')


def _se_band(mean: np.ndarray, se: np.ndarray, n: np.ndarray) -> Band:
    """A band whose range is not known (a DSMC reference carries none): mean -+ se stands for
    it (Band.interval("se"))."""
    lo, hi = Band(mean, se, mean, mean, n).interval("se")
    return Band(mean, se, lo, hi, n)


@dataclass(frozen=True)
class BoltzmannCurve:
    """The DSMC reference of an event-driven job on its tau grid: the mean ``T`` and ``R`` of
    ``replicas`` DSMC runs (``job_ids``), their standard errors ``T_se``, ``R_se`` (NaN with
    one run), and the server's ``split`` (per theory and quantity: closure, spatial and total,
    each {"final", "max_abs"}, from ``split["tau_from"]`` on)."""
    tau: np.ndarray
    T: np.ndarray
    R: np.ndarray
    T_se: np.ndarray
    R_se: np.ndarray
    replicas: int
    job_ids: tuple[int, ...]
    split: Mapping[str, Any]

    def band(self, quantity: str) -> Band:
        """The DSMC mean of "T" or "R" with its standard error (the range: mean -+ se)."""
        if quantity not in ("T", "R"):
            raise ValueError(f'quantity must be "T" or "R", got {quantity!r}')
        mean, se = (self.T, self.T_se) if quantity == "T" else (self.R, self.R_se)
        return _se_band(mean, se, np.full(mean.shape, self.replicas))

    def closure(self, quantity: str, theory: np.ndarray) -> Band:
        """DSMC/theory - 1 with its standard error (se/theory): the closure part of a
        deviation."""
        b = self.band(quantity)
        mean = relative_deviation(b.mean, theory)
        se = relative_deviation(b.se, theory) + 1.0  # se / theory, NaN where that has none
        return _se_band(mean, se, b.n)


@dataclass(frozen=True)
class Point:
    """The replicas of one parameter point on their common tau grid.

    Attributes:
        params: the point's parameters (the grid axes and the common ones; ``mu`` a float).
        tau: the common grid, shape (n_tau,).
        T, R: shape (replicas, n_tau).
        theories: theory name -> {"T": array, "R": array} on ``tau``, for the theories the
            server could compute; ``theory_errors`` says why the others are missing.
        job_ids, seeds: one per replica, in the sweep's order.
        boltzmann: the DSMC reference of the point (None without one).
    """
    params: dict[str, Any]
    tau: np.ndarray
    T: np.ndarray
    R: np.ndarray
    theories: Mapping[str, Mapping[str, np.ndarray]] = field(default_factory=dict)
    theory_errors: Mapping[str, str] = field(default_factory=dict)
    job_ids: tuple[int, ...] = ()
    seeds: tuple[int, ...] = ()
    boltzmann: BoltzmannCurve | None = None

    @classmethod
    def from_replicas(cls, params: Mapping[str, Any], taus: Sequence[np.ndarray],
                      Ts: Sequence[np.ndarray], Rs: Sequence[np.ndarray],
                      theories: Mapping[str, Mapping[str, np.ndarray]] | None = None,
                      theory_errors: Mapping[str, str] | None = None,
                      job_ids: Iterable[int] = (), seeds: Iterable[int] = (),
                      boltzmann: BoltzmannCurve | None = None) -> "Point":
        """Stack replicas that share one tau grid (ValueError naming the replica if not)."""
        if not taus:
            raise ValueError("a point needs at least one replica")
        tau = np.asarray(taus[0], dtype=float)
        ids = tuple(int(i) for i in job_ids)
        for k, other in enumerate(taus[1:], start=1):
            other = np.asarray(other, dtype=float)
            if other.shape != tau.shape or not np.allclose(other, tau, rtol=1e-12, atol=0.0):
                who = f"job {ids[k]}" if k < len(ids) else f"replica {k}"
                raise ValueError(f"{who} has another tau grid than the first replica of its "
                                 "point: replicas are combined on a common grid")
        T = np.vstack([np.asarray(t, dtype=float) for t in Ts])
        R = np.vstack([np.asarray(r, dtype=float) for r in Rs])
        if T.shape != (len(taus), tau.size) or R.shape != T.shape:
            raise ValueError(f"T and R must have one row of {tau.size} samples per replica")
        th = {name: {"T": np.asarray(c["T"], dtype=float), "R": np.asarray(c["R"], dtype=float)}
              for name, c in (theories or {}).items()}
        return cls(dict(params), tau, T, R, th, dict(theory_errors or {}), ids,
                   tuple(int(s) for s in seeds), boltzmann)

    @property
    def n_replicas(self) -> int:
        return int(self.T.shape[0])

    def samples(self, quantity: str) -> np.ndarray:
        """The replicas' values of ``quantity`` ("T", "R" or "R/T"), shape (replicas, n_tau)."""
        _check_quantity(quantity)
        if quantity == "R/T":
            return ratio(self.R, self.T)
        return self.T if quantity == "T" else self.R

    def band(self, quantity: str) -> Band:
        """Mean, standard error and range of ``quantity`` over the replicas."""
        return combine(self.samples(quantity))

    def has_theory(self, theory: str) -> bool:
        _check_theory(theory)
        return theory in self.theories

    def theory(self, quantity: str, theory: str = DEFAULT_THEORY) -> np.ndarray:
        """The theory's ``quantity`` on ``tau`` (LookupError, with the server's reason, when
        the theory was not computed for this point)."""
        _check_quantity(quantity)
        _check_theory(theory)
        curve = self.theories.get(theory)
        if curve is None:
            reason = self.theory_errors.get(theory, "not computed")
            raise LookupError(f"theory {theory!r} at {self.label()}: {reason}")
        if quantity == "R/T":
            return ratio(curve["R"], curve["T"])
        return curve[quantity]

    def deviation(self, quantity: str, theory: str = DEFAULT_THEORY) -> Band:
        """simulation/theory - 1 of every replica, combined (mean, standard error, range)."""
        return combine(relative_deviation(self.samples(quantity), self.theory(quantity, theory)))

    def label(self, keys: Sequence[str] = ("eps", "mu", "beta0")) -> str:
        """"eps=0.9, mu=inf, beta0=0.5" (the keys the point has)."""
        return ", ".join(f"{k}={_text(self.params[k])}" for k in keys if k in self.params)


def _text(value: Any) -> str:
    if isinstance(value, float):
        return "inf" if value == math.inf else f"{value:g}"
    return str(value)
