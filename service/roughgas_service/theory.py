"""HCS theory of Herbst, Huthmann & Zippelius (2000): rough spheres with Coulomb friction.

Equation names are the paper's ``\\label``s (``../shared/paper/herbst-huthmann-zippelius-2000.tex``);
``NOTES.md`` beside it is authoritative for conventions and misprints.  Two variants (``THEORIES``):

* ``"paper"``: the HCS equations (dgl1) and f(x) (asymratio8d) exactly as printed (with eta in f,
  NOTES.md item 2); reproduces the paper's mu1 = 0.08507, mu2 = 0.16222.
* ``"consistent"``: the Gaussian average of the paper's own collision rule (NOTES.md item 1): the
  factor (1 + cos^2 g0 + 2 r cos^2 g0)/(1 + r cos^2 g0) of the translational eta0^2 term is 1.
  Only this variant accepts a roughness floor ``beta_min > -1`` (by quadrature, ``theory_average``).

Bad arguments raise ``errors.InputError`` (a ValueError) naming the parameter and its range.

Reduced units (NOTES.md): T = T_tr/T_tr(0), R = T_rot/T_tr(0), tau = nu sqrt(T_tr(0)) t, nu = 1,
T(0) = 1; r = R/(q T) and k = R/T.  Notation: zeta0 = |cot gamma0|, so gamma0 = pi/2 + arctan(zeta0),
and phi(z) = arctan(z)/z with phi(0) = 1.  The printed arctan term is rewritten without the 0/0 of
mu = inf: arctan(sqrt(1+r) cot g0) / (sqrt(1+r) cos g0) = phi(sqrt(1+r) zeta0) / sin g0 (-> 1).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from roughgas_service.errors import InputError, interval, number_text
from roughgas_service.theory_average import gaussian_rates
from roughgas_service.theory_ratio import find_zeros, sup_of

THEORIES = ("paper", "consistent")
Theory = Literal["paper", "consistent"]
Array = NDArray[np.float64]

_RTOL = 1e-10
_ATOL = 1e-12


# ----------------------------------------------------------------------------- validation
def _real(name: str, value: object) -> float:
    try:
        out = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(name, f"{name} must be a real number, got {value!r}",
                         "a real number") from None
    if math.isnan(out):
        raise InputError(name, f"{name} must be a real number, got nan", "a real number")
    return out


def _in(
    name: str,
    value: object,
    lo: float,
    hi: float,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> float:
    """Validate value in [lo, hi] (open ends on request); InputError naming the parameter."""
    v = _real(name, value)
    if not ((lo < v) if lo_open else (lo <= v)) or not ((v < hi) if hi_open else (v <= hi)):
        allowed = interval(lo, hi, lo_open, hi_open)
        raise InputError(name, f"{name} must be in {allowed}, got {number_text(v)}", allowed)
    return v


def _theory(theory: object) -> Theory:
    if theory not in THEORIES:
        raise InputError("theory", f"theory must be one of {THEORIES}, got {theory!r}",
                         " or ".join(f'"{t}"' for t in THEORIES))
    return theory  # type: ignore[return-value]


@dataclass(frozen=True)
class _Model:
    """Validated parameters and the derived constants of eqs. (betagamma), (gamma0x), (dgl1)."""

    eps: float
    mu: float
    beta0: float
    q: float
    theory: Theory
    beta_min: float

    @property
    def paper(self) -> bool:
        return self.theory == "paper"

    @property
    def eta(self) -> float:
        """eta = q (1 + beta0) / (2 (1 + q)), the sticking value (used in asymratio8d)."""
        return self.q * (1.0 + self.beta0) / (2.0 * (1.0 + self.q))

    @property
    def slope(self) -> float:
        """C in beta* = -1 + C zeta, eq. (betagamma): C = (1 + q)/q (1 + eps) mu."""
        return (1.0 + self.q) / self.q * (1.0 + self.eps) * self.mu

    @property
    def zeta0(self) -> float:
        """|cot gamma0| from eq. (gamma0x); inf at mu = 0, 0 at mu = inf or beta0 = -1."""
        if self.mu == 0.0:
            return math.inf
        return (1.0 + self.beta0) / self.slope

    @property
    def sin0(self) -> float:
        z = self.zeta0
        return 0.0 if z == math.inf else 1.0 / math.hypot(1.0, z)

    @property
    def cos0(self) -> float:
        z = self.zeta0
        return -1.0 if z == math.inf else -z / math.hypot(1.0, z)

    @property
    def haff(self) -> bool:
        """True if eta0 = 0 (mu = 0, or so small that zeta0 overflows, or beta0 = -1) and there is
        no floor: eta = 0 in every collision and rotation decouples (Haff's law)."""
        return (self.zeta0 == math.inf or self.beta0 == -1.0) and self.beta_min == -1.0


def _model(
    eps: object,
    mu: object,
    beta0: object,
    q: object,
    theory: object = "paper",
    beta_min: object = -1.0,
) -> _Model:
    th = _theory(theory)
    b0 = _in("beta0", beta0, -1.0, 1.0)
    bmin = _real("beta_min", beta_min)
    if not -1.0 <= bmin <= b0:
        raise InputError("beta_min", f"beta_min must be in [-1, beta0] = "
                         f"{interval(-1.0, b0)}, got {number_text(bmin)}", interval(-1.0, b0))
    if bmin > -1.0 and th != "consistent":
        raise InputError("beta_min", f"beta_min > -1 requires theory='consistent', got "
                         f"theory={th!r}", "-1 unless theory='consistent'")
    return _Model(
        eps=_in("eps", eps, 0.0, 1.0),
        mu=_in("mu", mu, 0.0, math.inf),
        beta0=b0,
        q=_in("q", q, 0.0, 1.0, lo_open=True),
        theory=th,
        beta_min=bmin,
    )


def _phi(z: Array | float) -> Array:
    """arctan(z)/z for z >= 0 (inf allowed), with the series 1 - z^2/3 near 0."""
    z = np.asarray(z, dtype=float)
    safe = np.where(z > 1e-6, z, 1.0)
    return np.where(z > 1e-6, np.arctan(safe) / safe, 1.0 - z * z / 3.0)


def _out(value: Array, like: ArrayLike) -> Array | float:
    return float(value) if np.ndim(like) == 0 else value


def _pair(
    a: Array, b: Array, T: ArrayLike, R: ArrayLike
) -> tuple[Array | float, Array | float]:
    """Floats for scalar (T, R), broadcast arrays otherwise."""
    if np.ndim(T) == 0 and np.ndim(R) == 0:
        return float(a), float(b)
    a, b = np.broadcast_arrays(a, b)
    return a.copy(), b.copy()


# ----------------------------------------------------------------------------- beta, gamma0
def gamma0(*, eps: float, mu: float, beta0: float, q: float = 0.4) -> float:
    """Limiting impact angle gamma0 in [pi/2, pi] of eq. (gamma0x).

    cot gamma0 = -q/(1+q) (1+beta0)/(1+eps) / mu, so mu = 0 -> pi, mu = inf -> pi/2.  For
    beta0 = -1 (and mu > 0) eq. (gamma0x) gives cot gamma0 = 0, i.e. pi/2: beta* >= -1 = beta0 for
    every angle, so no collision slides.  (eta = 0 then and gamma0 does not enter the dynamics.)
    """
    return math.pi / 2 + math.atan(_model(eps, mu, beta0, q).zeta0)


def _beta_of_zeta(zeta: Array, m: _Model) -> Array:
    """beta = max(beta_min, min(beta0, -1 + C zeta)), eqs. (betagamma), (betax), zeta = |cot gamma|."""
    if m.mu == math.inf:
        return np.full_like(zeta, max(m.beta_min, m.beta0))
    # C zeta with C zeta = 0 at zeta = 0 (grazing: no normal impulse, no friction) for every
    # finite mu, also where C overflows to inf (mu near the largest double): not inf * 0 = nan
    friction = np.multiply(m.slope, zeta, out=np.zeros_like(zeta), where=zeta > 0.0)
    return np.maximum(m.beta_min, np.minimum(m.beta0, -1.0 + friction))


def beta(
    gamma: ArrayLike,
    *,
    eps: float,
    mu: float,
    beta0: float,
    q: float = 0.4,
    beta_min: float = -1.0,
) -> Array | float:
    """Tangential restitution beta(gamma) of eqs. (betagamma), (betax) with the roughness floor.

    beta = max(beta_min, min(beta0, beta*)), beta* = -1 - (1+q)/q (1+eps) mu cot gamma, for gamma in
    [pi/2, pi] (vectorised).  mu = inf gives the constant beta0 (also at gamma = pi/2).
    """
    m = _model(eps, mu, beta0, q, "consistent", beta_min)  # the floor itself is theory-free
    g = np.asarray(gamma, dtype=float)
    if not np.all((g >= math.pi / 2) & (g <= math.pi)):
        raise InputError("gamma", f"gamma must be in [pi/2, pi], got values in [{g.min():g}, "
                         f"{g.max():g}]", "[pi/2, pi]")
    zeta = np.maximum(0.0, -np.cos(g) / np.sin(g))
    return _out(_beta_of_zeta(zeta, m), gamma)


# ----------------------------------------------------------------------------- HCS equations
def _rates(k: Array | float, m: _Model) -> tuple[Array, Array]:
    """(A, B) with dT/dtau = -T^{3/2} A and dR/dtau = T^{3/2} B at the ratio k = R/T, eq. (dgl1).

    ``paper``: (dgl1) as printed; ``consistent``: NOTES.md item 1; beta_min > -1: the quadrature
    of ``theory_average``.  Works on floats and arrays.
    """
    k = np.asarray(k, dtype=float)
    if m.beta_min > -1.0:
        return gaussian_rates(
            k,
            eps=m.eps,
            q=m.q,
            eta_of_zeta=lambda z: m.q * (1.0 + _beta_of_zeta(z, m)) / (2.0 * (1.0 + m.q)),
            kinks=() if m.mu in (0.0, math.inf) else ((1.0 + m.beta_min) / m.slope, m.zeta0),
        )
    normal = (1.0 - m.eps * m.eps) / 4.0
    if m.haff:
        return np.full_like(k, normal), np.zeros_like(k)
    s, c = m.sin0, m.cos0
    r = k / m.q
    y = 1.0 + r * c * c
    bracket = s / y + _phi(np.sqrt(1.0 + r) * m.zeta0) / s
    eta0 = m.eta * s
    factor = (1.0 + c * c + 2.0 * r * c * c) / y if m.paper else 1.0
    a = normal - eta0 * eta0 * (1.0 + r) * factor / y + 0.5 * eta0 * bracket
    b = eta0 / (2.0 * m.q) * (2.0 * eta0 * (1.0 + r) / y - k * bracket)
    return a, b


def rhs(
    T: ArrayLike,
    R: ArrayLike,
    *,
    eps: float,
    mu: float,
    beta0: float,
    q: float = 0.4,
    theory: str = "paper",
    beta_min: float = -1.0,
) -> tuple[Array | float, Array | float]:
    """(dT/dtau, dR/dtau) of the HCS equations (dgl1) in reduced units (nu = 1), vectorised.

    T > 0, R >= 0.  mu = 0 or beta0 = -1: eta0 = 0, Haff's law dT/dtau = -T^{3/2}(1-eps^2)/4, dR = 0.
    mu = inf: gamma0 = pi/2 and the arctan term tends to 1/sin gamma0 = 1.
    """
    m = _model(eps, mu, beta0, q, theory, beta_min)
    t = np.asarray(T, dtype=float)
    rr = np.asarray(R, dtype=float)
    if not np.all(np.isfinite(t) & (t > 0)):
        raise InputError("T", "T must be in (0, inf)", "(0, inf)")
    if not np.all(np.isfinite(rr) & (rr >= 0)):
        raise InputError("R", "R must be in [0, inf)", "[0, inf)")
    a, b = _rates(rr / t, m)
    scale = t**1.5
    return _pair(-scale * a, scale * b, T, R)


@dataclass(frozen=True, eq=False)
class Curve:
    """T(tau), R(tau) on the grid tau; ``T, R = curve(...)`` unpacks the two energy arrays."""

    tau: Array
    T: Array
    R: Array

    def __iter__(self) -> Iterator[Array]:
        yield self.T
        yield self.R


_TAU_GRID = "a non-decreasing 1-d array of finite values >= 0"


def _tau_grid(tau: ArrayLike | None, n: int, tau_min: float, tau_max: float) -> Array:
    if tau is None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
            raise InputError("n", f"n must be an integer >= 2, got {n!r}", "integer >= 2")
        lo = _in("tau_min", tau_min, 0.0, math.inf, lo_open=True, hi_open=True)
        hi = _in("tau_max", tau_max, lo, math.inf, lo_open=True, hi_open=True)
        return np.logspace(math.log10(lo), math.log10(hi), n)
    grid = np.array(tau, dtype=float, ndmin=1)
    if grid.ndim != 1 or not np.all(np.isfinite(grid) & (grid >= 0)):
        raise InputError("tau", "tau must be a 1-d array of finite values >= 0", _TAU_GRID)
    if np.any(np.diff(grid) < 0):
        raise InputError("tau", "tau must be non-decreasing", _TAU_GRID)
    return grid


def curve(
    *,
    eps: float,
    mu: float,
    beta0: float,
    tau: ArrayLike | None = None,
    n: int = 200,
    tau_max: float = 1e6,
    tau_min: float = 1e-2,
    R0: float = 0.0,
    q: float = 0.4,
    theory: str = "paper",
    beta_min: float = -1.0,
) -> Curve:
    """Solve the HCS equations (dgl1) from T(0) = 1, R(0) = R0 on a tau grid.

    tau=None: n log-spaced points in [tau_min, tau_max]; a caller grid is non-decreasing, may hold 0.
    Integrated in log time s = ln(1 + tau) for the state (w, v) = (ln T^{-1/2}, ln(1 + R/T)):
        dw/ds = (1 + tau) T^{1/2} A / 2,   dv/ds = (1 + tau) T^{1/2} (B + k A) / (1 + k),
    all O(1) rates (NOTES.md numerical advice), with LSODA at rtol 1e-10; fine to tau = 1e20.
    mu = 0 or beta0 = -1 (no floor): exact Haff's law T = (1 + (1-eps^2) tau/8)^-2, R = R0.
    """
    m = _model(eps, mu, beta0, q, theory, beta_min)
    r0 = _in("R0", R0, 0.0, math.inf, hi_open=True)
    grid = _tau_grid(tau, n, tau_min, tau_max)
    if m.haff:
        T = (1.0 + (1.0 - m.eps**2) * grid / 8.0) ** -2
        return Curve(tau=grid, T=T, R=np.full_like(grid, r0))
    s_all = np.log1p(grid)
    s, inverse = np.unique(s_all, return_inverse=True)

    def fun(si: float, y: Array) -> list[float]:
        k = math.expm1(y[1])
        a, b = _rates(k, m)
        c = math.exp(si - y[0])
        return [0.5 * c * float(a), c * float(b + k * a) / (1.0 + k)]

    y0 = [0.0, math.log1p(r0)]
    if s[-1] == 0.0:
        w, v = np.zeros_like(s_all), np.full_like(s_all, y0[1])
    else:
        sol = solve_ivp(
            fun, (0.0, s[-1]), y0, method="LSODA", t_eval=s, rtol=_RTOL, atol=_ATOL
        )
        if not sol.success:
            raise RuntimeError(f"HCS integration failed: {sol.message}")
        w, v = sol.y[0][inverse], sol.y[1][inverse]
    T = np.exp(-2.0 * w)
    return Curve(tau=grid, T=T, R=np.expm1(v) * T)


# ----------------------------------------------------------------------------- f, g, mu1, mu2
def _f_of_u(u: Array | float, m: _Model) -> Array:
    """f at x = 1 + u, eq. (asymratio8d) with eta (NOTES.md item 2), cot gamma0 = -zeta0.

    ``paper``: as printed; ``consistent``: the factor (1 + 2x^2 cot^2)/(1 + x^2 cot^2) is 1
    (NOTES.md item 1).  arctan(x cot g0)/(x cot g0) = phi(x zeta0); at mu = inf, zeta0 = 0.
    """
    u = np.asarray(u, dtype=float)
    normal = (1.0 - m.eps * m.eps) / 2.0
    if m.haff:
        return np.full_like(u, -normal)
    x = 1.0 + u
    xz = x * m.zeta0
    d = 1.0 + xz * xz
    factor = 2.0 - 1.0 / d if m.paper else 1.0
    q, eta = m.q, m.eta
    sticking = 2.0 * eta * eta * x * x / d * (factor - 1.0 / (q * q * u * (2.0 + u)))
    return sticking + eta * (1.0 - q) / q * (1.0 / d + _phi(xz)) - normal


def _x_arg(x: ArrayLike) -> Array:
    arr = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(arr) & (arr > 1.0)):
        raise InputError("x", "x must be finite and > 1", "(1, inf)")
    return arr


def f(
    x: ArrayLike, *, eps: float, mu: float, beta0: float, q: float = 0.4, theory: str = "paper"
) -> Array | float:
    """f(x) of eq. (asymratio8d), x = sqrt(1 + k/q) > 1 (vectorised).

    Exactly (to round-off) the constant-ratio condition of (dgl1) of the same theory:
    k dT/dtau - dR/dtau = T^{3/2} (k/2) f(x) with k = q (x^2 - 1); zeros are the candidate
    asymptotic ratios.  mu = inf is the finite limit zeta0 = 0; mu = 0 or beta0 = -1 gives
    the constant -(1 - eps^2)/2.
    """
    m = _model(eps, mu, beta0, q, theory)
    arr = _x_arg(x)
    return _out(_f_of_u(arr - 1.0, m), x)


def g(
    x: ArrayLike, *, eps: float, mu: float, beta0: float, q: float = 0.4, theory: str = "paper"
) -> Array | float:
    """g(x) = x f(x), the function whose shape decides the phase (paper, text after eq. bedingung)."""
    m = _model(eps, mu, beta0, q, theory)
    arr = _x_arg(x)
    return _out(arr * _f_of_u(arr - 1.0, m), x)


def mu2(*, eps: float, theory: str = "paper") -> float:
    """mu2, eq. (bedingung): f(inf) > 0 iff mu > mu2.

    paper: lim f = (1+eps)^2 mu^2 - (1-eps^2)/2 (eq. limitunendlich), mu2 = sqrt((1-eps)/(2(1+eps)));
    consistent: lim f = (1+eps)^2 mu^2 / 2 - (1-eps^2)/2, mu2 = sqrt((1-eps)/(1+eps)) (NOTES.md item 1).
    """
    e = _in("eps", eps, 0.0, 1.0)
    half = 2.0 if _theory(theory) == "paper" else 1.0
    return math.sqrt((1.0 - e) / (half * (1.0 + e)))


def _g_of_u(m: _Model) -> Callable[[Array], Array]:
    return lambda u: (1.0 + u) * _f_of_u(u, m)


def _g_tail(m: _Model) -> float:
    """lim_{x->inf} g(x) at mu = mu2, where f(inf) = 0: the 1/x term of f gives
    g -> eta (1-q)/q (pi/2)/zeta0 = pi (1-q)(1+eps) mu / (4q) (both theories)."""
    return math.pi * (1.0 - m.q) * (1.0 + m.eps) * m.mu / (4.0 * m.q)


def mu1(*, eps: float, beta0: float, q: float = 0.4, theory: str = "paper") -> float:
    """mu1(eps, beta0): the smallest mu at which the global maximum of g(x) over x > 1 reaches 0.

    G(mu) = sup_{x>1} g(x; mu) is found on a log grid of x - 1 in [1e-14, 1e12] (the tangency can
    sit at x ~ 1e5, NOTES.md item 3), refined by a bounded scalar optimiser around each discrete
    local maximum.  G(0) = -(1-eps^2)/2 < 0 and G(mu2) >= lim_{x->inf} g = ``_g_tail`` > 0, so
    brentq finds the root on [0, mu2].  (G falls and then rises on [0, mu2]; a scan over q in
    [0.1, 1], eps, beta0 and both theories found a single sign change, i.e. the first touch.)

    Edge cases, all returning mu2: eps = 1 (mu2 = mu1 = 0); q = 1 (the eta (1-q)/q term vanishes,
    f < f(inf) for every x, so zeros exist only above mu2); beta0 = -1, the limit beta0 -> -1+
    (NOTES.md item 5: gamma0 -> pi/2 and the tangency runs off to x ~ 1/zeta0).  At beta0 = -1
    itself eta = 0: f has no zero for any mu and the phase is "smooth" (``asymptote``).
    """
    b0 = _in("beta0", beta0, -1.0, 1.0)
    hi = mu2(eps=eps, theory=theory)
    m_hi = _model(eps, hi, b0, q, theory)
    if hi == 0.0 or b0 == -1.0 or m_hi.q == 1.0:
        return hi

    def sup_g(mu_: float) -> float:
        if mu_ >= hi:
            return _g_tail(m_hi)
        m = _Model(m_hi.eps, mu_, b0, m_hi.q, m_hi.theory, -1.0)
        return sup_of(_g_of_u(m))

    return brentq(sup_g, 0.0, hi, xtol=1e-14, rtol=1e-13)


# ----------------------------------------------------------------------------- zeros, phases
def _tail_sign(m: _Model) -> float:
    """Sign of f(inf), eq. (limitunendlich); consistent: NOTES.md item 1.

    mu**2 overflows above about 1.3e154; from mu = 1e150 on the first term is at least 5e299
    against (1 - eps^2)/2 <= 1/2, so capping mu there keeps the sign exactly (+1, as at mu = inf).
    """
    mu = min(m.mu, 1e150)
    lim = (1.0 + m.eps) ** 2 * mu**2 * (1.0 if m.paper else 0.5) - (1.0 - m.eps**2) / 2.0
    return float(np.sign(lim))


def _martin_ratio(m: _Model) -> float:
    """k = X + sqrt(X^2 + 1), eq. (asymratioMARTINx): the one zero of f at mu = inf (both theories,
    since the consistent correction vanishes at gamma0 = pi/2)."""
    q, eta = m.q, m.eta
    x = q / (2 * eta**2) * ((1 - m.eps**2) / 4 + eta**2 * (1 - q * q) / q**2 - eta * (1 - q) / q)
    return x + math.hypot(x, 1.0) if x >= 0 else 1.0 / (math.hypot(x, 1.0) - x)


def _zeros(m: _Model) -> tuple[float, ...]:
    if m.haff:
        return ()
    if m.mu == math.inf:
        return (_martin_ratio(m),)
    us = find_zeros(lambda u: _f_of_u(u, m), _tail_sign(m))
    return tuple(m.q * u * (2.0 + u) for u in us)


def zeros(
    *, eps: float, mu: float, beta0: float, q: float = 0.4, theory: str = "paper"
) -> tuple[float, ...]:
    """The ratios k = q (x0^2 - 1) at all zeros x0 > 1 of f, eq. (asymratio8d), ascending.

    mu = inf: the closed form of eq. (asymratioMARTINx).  mu = 0 or beta0 = -1: () (dR/dtau = 0,
    no constant-ratio solution; at eps = 1 f vanishes identically there and () is returned too).
    """
    return _zeros(_model(eps, mu, beta0, q, theory))


@dataclass(frozen=True)
class Asymptote:
    """Predicted long-time state (section 3.3): phase, zeros k, ratio reached from R0, mu1, mu2."""

    phase: Literal["rough", "intermediate", "smooth"]
    zeros: tuple[float, ...]
    ratio: float | None
    reached: Literal["constant_ratio", "surviving_rotation"]
    mu1: float
    mu2: float


def asymptote(
    *,
    eps: float,
    mu: float,
    beta0: float,
    q: float = 0.4,
    theory: str = "paper",
    R0: float = 0.0,
) -> Asymptote:
    """Asymptotic state reached from R(0)/T(0) = R0 (section 3.3, figs. FunktionGvonX, CriticalMus).

    d(R/T)/dtau = -T^{1/2} (k/2) f(x): the ratio rises where f < 0 (always just above k = 0) and falls
    where f > 0, so zeros alternate stable/unstable starting with a stable one.  Phase: "smooth" (no
    zero: R tends to a constant, T ~ tau^-2), "rough" (one zero, reached from every R0),
    "intermediate" (two zeros: the smaller is reached if R0 < the larger, else the rotational energy
    survives).  mu = 0 or beta0 = -1: "smooth" with R = R0 for ever.
    """
    m = _model(eps, mu, beta0, q, theory)
    r0 = _in("R0", R0, 0.0, math.inf, hi_open=True)
    zs = _zeros(m)
    below = sum(1 for z in zs if z <= r0)
    if below % 2:
        ratio: float | None = zs[below - 1]
    else:
        ratio = zs[below] if below < len(zs) else None
    return Asymptote(
        phase="smooth" if not zs else ("rough" if len(zs) % 2 else "intermediate"),
        zeros=zs,
        ratio=ratio,
        reached="surviving_rotation" if ratio is None else "constant_ratio",
        mu1=mu1(eps=m.eps, beta0=m.beta0, q=m.q, theory=m.theory),
        mu2=mu2(eps=m.eps, theory=m.theory),
    )


@dataclass(frozen=True, eq=False)
class PhaseDiagram:
    """Critical lines mu1(eps) and mu2(eps) at fixed beta0 (fig. CriticalMus)."""

    eps: Array
    mu1: Array
    mu2: Array


def phase_diagram(
    *, beta0: float, eps: ArrayLike | None = None, q: float = 0.4, theory: str = "paper"
) -> PhaseDiagram:
    """mu1 and mu2 over eps (default: 100 equally spaced values in the open interval (0, 1))."""
    grid = np.linspace(0.0, 1.0, 102)[1:-1] if eps is None else np.array(eps, float, ndmin=1)
    if grid.ndim != 1 or not np.all((grid >= 0.0) & (grid <= 1.0)):
        raise InputError("eps", "eps must be a 1-d array of values in [0, 1]",
                         "each value in [0, 1]")
    one = [mu1(eps=e, beta0=beta0, q=q, theory=theory) for e in grid]
    two = [mu2(eps=e, theory=theory) for e in grid]
    return PhaseDiagram(eps=grid, mu1=np.array(one), mu2=np.array(two))


# ----------------------------------------------------------------------------- small mu
@dataclass(frozen=True)
class SmallMuExpansion:
    """Leading order in delta = pi - gamma0 of (dgl1), section 3.3 (same for both theories).

    dT/dtau = -T^{3/2} (1-eps^2)/4,  dR/dtau = -rate T R / sqrt(T + R/q),
    rate = pi delta (1+beta0) / (8 (1+q)); for R >> q T, with Haff's T:
    sqrt(R(tau)) = const + coefficient / tau,  coefficient = 4 pi delta (1+beta0) sqrt(q)
    / ((1+q)(1-eps^2)^2), with 4 where the paper prints 8 (NOTES.md item 4).
    """

    eps: float
    q: float
    delta: float
    rate: float
    coefficient: float

    def rates(self, T: ArrayLike, R: ArrayLike) -> tuple[Array | float, Array | float]:
        """(dT/dtau, dR/dtau) of the expanded equations."""
        t, r = np.asarray(T, dtype=float), np.asarray(R, dtype=float)
        d_t = -(t**1.5) * (1.0 - self.eps**2) / 4.0
        d_r = -self.rate * t * r / np.sqrt(t + r / self.q)
        return _pair(d_t, d_r, T, R)


def small_mu_expansion(
    *, eps: float, mu: float, beta0: float, q: float = 0.4
) -> SmallMuExpansion:
    """The small-mu expansion of section 3.3 with delta = pi - gamma0 = arctan(1/zeta0) (eq. gamma0x).

    Valid to leading order in delta; as mu -> 0 the full ``rhs`` approaches ``rates`` with relative
    errors O(delta).  eps = 1 is excluded (T does not decay and the 1/tau law does not apply).
    """
    e = _in("eps", eps, 0.0, 1.0, hi_open=True)
    m = _model(e, mu, beta0, q)
    delta = math.pi / 2 - math.atan(m.zeta0)
    rate = math.pi * delta * (1.0 + m.beta0) / (8.0 * (1.0 + m.q))
    coefficient = (
        4.0 * math.pi * delta * (1.0 + m.beta0) * math.sqrt(m.q) / ((1.0 + m.q) * (1.0 - e * e) ** 2)
    )
    return SmallMuExpansion(eps=e, q=m.q, delta=delta, rate=rate, coefficient=coefficient)
