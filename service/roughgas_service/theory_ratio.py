"""Robust global maximum and zeros of g(x) = x f(x) over x > 1 (NOTES.md item 3).

The functions work on u = x - 1 > 0 (so that x^2 - 1 = u (2 + u) is exact near x = 1) and take a
vectorised ``fun(u)``.  The search grid is log-spaced in u from 1e-14 to 1e12: f can have two local
maxima and the tangency defining mu1 can sit at x ~ 1e5.  Beyond 1e12 the round-off of f (~1e-17)
times x is no longer small against g, so larger x is reached only through the known x -> inf limit
(the sign of f(inf), see ``find_zeros``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq, minimize_scalar

Array = NDArray[np.float64]
Fun = Callable[[Array], Array]

_LOG_U = np.linspace(-14.0, 12.0, 521)
_U = 10.0**_LOG_U


def _scalar(fun: Fun) -> Callable[[float], float]:
    return lambda u: float(fun(np.asarray(u)))


def _refine(fun: Fun, i: int, sign: float) -> tuple[float, float]:
    """Bounded optimisation of sign*fun around grid point i; returns (u*, fun(u*))."""
    res = minimize_scalar(
        lambda t: -sign * float(fun(np.asarray(10.0**t))),
        bounds=(_LOG_U[i - 1], _LOG_U[i + 1]),
        method="bounded",
        options={"xatol": 1e-10},
    )
    return 10.0 ** float(res.x), -sign * float(res.fun)


def _extrema(vals: Array, sign: float) -> Array:
    """Interior indices of discrete local maxima of sign*vals."""
    v = sign * vals
    return np.flatnonzero((v[1:-1] >= v[:-2]) & (v[1:-1] >= v[2:])) + 1


def sup_of(fun: Fun) -> float:
    """Supremum of fun over the grid, every discrete local maximum refined."""
    vals = fun(_U)
    best = float(np.max(vals))
    for i in _extrema(vals, 1.0):
        best = max(best, _refine(fun, int(i), 1.0)[1])
    return best


def find_zeros(fun: Fun, tail_sign: float) -> list[float]:
    """All zeros u > 0 of fun, ascending.

    Sign changes on the grid are solved by brentq.  Tangency care: every discrete local maximum
    below 0 (minimum above 0) is refined; if the refined extremum crosses 0, both zeros around it are
    solved.  ``tail_sign`` is the sign of lim_{u->inf} fun; if the last grid value has the other
    sign, a zero lies beyond the grid and is bracketed by stepping u up by decades.
    """
    vals = fun(_U)
    scalar = _scalar(fun)

    def root(a: float, b: float) -> float:
        return brentq(scalar, a, b, xtol=1e-300, rtol=1e-14)

    sign = np.sign(vals)
    out = [root(_U[i], _U[i + 1]) for i in np.flatnonzero(sign[:-1] * sign[1:] < 0)]
    out += [float(_U[i]) for i in np.flatnonzero(vals == 0.0)]
    for s in (1.0, -1.0):
        for i in _extrema(vals, s):
            if s * vals[i] >= 0:
                continue
            u, val = _refine(fun, int(i), s)
            if s * val > 0:
                out += [root(_U[i - 1], u), root(u, _U[i + 1])]
    if tail_sign * vals[-1] < 0:
        lo = float(_U[-1])
        for _ in range(40):
            hi = lo * 10.0
            if tail_sign * scalar(hi) > 0:
                out.append(root(lo, hi))
                break
            lo = hi
    return sorted(out)

