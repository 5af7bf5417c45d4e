"""Tests of roughgas_service.theory against the paper (Herbst, Huthmann & Zippelius 2000) and NOTES.md.

Equation and figure names are the paper's labels.  Random draws use fixed seeds.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from roughgas_service import theory as th
from roughgas_service.binding import collide_many
from roughgas_service.errors import InputError
from roughgas_service.theory_average import gaussian_rates

Q = 0.4


# ----------------------------------------------------------------------------- paper numbers
def test_paper_critical_values() -> None:
    """Fig. FunktionGvonX: mu1 = 0.08507, mu2 = 0.16222 (eps 0.9, beta0 0.5); fig.
    CrossoverAsFunctOfMu: mu1 = 0.08717 (eps 0.97, beta0 -0.99); eq. (bedingung) and NOTES item 1."""
    assert round(th.mu1(eps=0.9, beta0=0.5), 5) == 0.08507
    assert round(th.mu2(eps=0.9), 5) == 0.16222
    assert abs(th.mu1(eps=0.97, beta0=-0.99) - 0.08717) < 1e-4
    for eps in (0.0, 0.3, 0.9, 1.0):
        assert th.mu2(eps=eps, theory="consistent") == pytest.approx(
            math.sqrt((1 - eps) / (1 + eps)), abs=1e-15
        )
        assert th.mu2(eps=eps) == pytest.approx(math.sqrt((1 - eps) / (2 * (1 + eps))), abs=1e-15)


def test_mu1_is_tangency_of_global_maximum() -> None:
    """NOTES item 3: at mu1 the global max over x > 1 of g (eq. asymratio8d times x) touches 0,
    also when it sits at x ~ 1.6e3 (eps 0.97, beta0 -0.99) or ~1e5 (eps 0.01, beta0 -0.99)."""
    x = 1.0 + np.logspace(-8, 8, 400_001)
    for eps, beta0, theory, x_star in [
        (0.9, 0.5, "paper", 1.78),
        (0.97, -0.99, "paper", 1.6e3),
        (0.01, -0.99, "paper", 1.1e5),
        (0.9, 0.5, "consistent", 1.89),
    ]:
        m1 = th.mu1(eps=eps, beta0=beta0, theory=theory)
        below = th.g(x, eps=eps, mu=m1 * (1 - 1e-7), beta0=beta0, theory=theory)
        above = th.g(x, eps=eps, mu=m1 * (1 + 1e-7), beta0=beta0, theory=theory)
        assert below.max() < 0 < above.max()
        assert x[np.argmax(above)] == pytest.approx(x_star, rel=0.1)


def test_mu1_edge_cases() -> None:
    """NOTES item 5: mu1 -> mu2 as beta0 -> -1 (returned at beta0 = -1); eps = 1: mu1 = mu2 = 0."""
    for theory in th.THEORIES:
        m2 = th.mu2(eps=0.7, theory=theory)
        assert th.mu1(eps=0.7, beta0=-1.0, theory=theory) == m2
        gap = [m2 - th.mu1(eps=0.7, beta0=b, theory=theory) for b in (-0.9, -0.99, -0.999)]
        assert gap[0] > gap[1] > gap[2] > 0
        assert th.mu1(eps=1.0, beta0=0.5, theory=theory) == 0.0
    a = th.asymptote(eps=0.7, mu=5.0, beta0=-1.0)
    assert (a.phase, a.zeros, a.ratio) == ("smooth", (), None)


def test_phase_diagram() -> None:
    """Fig. CriticalMus: mu1(eps) < mu2(eps) on 100 values of eps in (0, 1), matching mu1, mu2."""
    pd = th.phase_diagram(beta0=0.5)
    assert pd.eps.shape == pd.mu1.shape == pd.mu2.shape == (100,)
    assert 0 < pd.eps[0] and pd.eps[-1] < 1
    assert np.all(pd.mu1 < pd.mu2)
    assert np.all(np.diff(pd.mu2) < 0)
    assert pd.mu1[37] == th.mu1(eps=pd.eps[37], beta0=0.5)


# ----------------------------------------------------------------------------- beta(gamma)
def test_beta_of_gamma() -> None:
    """Eqs. (betagamma), (gamma0x), (betax), fig. BetaVonGamma: beta is continuous, -1 at grazing
    incidence, beta0 for gamma >= gamma0; mu = 0 smooth, mu = inf constant; floor beta_min."""
    kw = dict(eps=0.5, beta0=0.5)
    g0 = th.gamma0(mu=0.3, **kw)
    assert th.beta(g0, mu=0.3, **kw) == pytest.approx(0.5, abs=1e-12)
    assert th.beta(math.pi / 2, mu=0.3, **kw) == pytest.approx(-1.0, abs=1e-12)
    gam = np.linspace(math.pi / 2, math.pi, 101)
    b = th.beta(gam, mu=0.3, **kw)
    assert np.all(np.diff(b) >= -1e-15) and np.all(b[gam >= g0] == 0.5)
    assert np.all(th.beta(gam, mu=math.inf, **kw) == 0.5)
    assert np.all(th.beta(gam[:-1], mu=0.0, **kw) == -1.0)
    assert np.min(th.beta(gam, mu=0.3, beta_min=-0.2, **kw)) == -0.2
    assert th.gamma0(mu=0.0, **kw) == math.pi and th.gamma0(mu=math.inf, **kw) == math.pi / 2
    assert th.gamma0(eps=0.5, mu=0.3, beta0=-1.0) == math.pi / 2


# ----------------------------------------------------------------------------- curves
def test_haff_law_exact() -> None:
    """(dgl1) at mu = 0 or beta0 = -1 (eta0 = 0): Haff's law T = (1 + (1-eps^2) tau/8)^-2, R = R0."""
    tau = np.array([0.0, 1e-3, 1.0, 1e3, 1e12])
    haff = (1 + (1 - 0.6**2) * tau / 8) ** -2
    for kw in (dict(mu=0.0, beta0=0.5), dict(mu=0.4, beta0=-1.0)):
        for theory in th.THEORIES:
            T, R = th.curve(eps=0.6, tau=tau, R0=0.7, theory=theory, **kw)
            np.testing.assert_allclose(T, haff, rtol=1e-15)
            assert np.all(R == 0.7)
            assert th.rhs(0.3, 0.7, eps=0.6, theory=theory, **kw)[1] == 0.0
    T, R = th.curve(eps=1.0, mu=0.0, beta0=0.5, tau=tau, R0=0.2)
    assert np.all(T == 1.0) and np.all(R == 0.2)


def test_curve_matches_direct_integration_of_rhs() -> None:
    """curve() (log-time, transformed state) against a direct (T, R) integration of (dgl1)."""
    tau = np.array([0.0, 0.5, 0.5, 3.0, 20.0])
    for theory, beta_min in (("paper", -1.0), ("consistent", -1.0), ("consistent", -0.6)):
        kw = dict(eps=0.8, mu=0.15, beta0=0.3, theory=theory, beta_min=beta_min)

        def fun(_t: float, y: np.ndarray, kw: dict = kw) -> list[float]:
            return list(th.rhs(y[0], y[1], **kw))

        ref = solve_ivp(fun, (0, 20), [1.0, 0.4], t_eval=np.unique(tau), rtol=1e-12, atol=1e-14,
                        method="DOP853")
        c = th.curve(tau=tau, R0=0.4, **kw)
        assert c.T[0] == 1.0 and c.R[0] == pytest.approx(0.4, rel=1e-15)
        np.testing.assert_allclose(c.T[[0, 1, 3, 4]], ref.y[0], rtol=1e-8)
        np.testing.assert_allclose(c.R[[0, 1, 3, 4]], ref.y[1], rtol=1e-8)
        assert c.T[1] == c.T[2]


def test_infinite_mu_ratio() -> None:
    """Eq. (asymratioMARTINx): at mu = inf the long-time R/T is X + sqrt(X^2 + 1), both theories."""
    eps, beta0 = 0.9, 0.5
    eta = Q * (1 + beta0) / (2 * (1 + Q))
    X = Q / (2 * eta**2) * ((1 - eps**2) / 4 + eta**2 * (1 - Q**2) / Q**2 - eta * (1 - Q) / Q)
    k = X + math.sqrt(X * X + 1)
    for theory in th.THEORIES:
        c = th.curve(eps=eps, mu=math.inf, beta0=beta0, tau=[1e12, 1e20], theory=theory)
        assert c.R[-1] / c.T[-1] == pytest.approx(k, rel=1e-8)
        assert th.zeros(eps=eps, mu=math.inf, beta0=beta0, theory=theory) == pytest.approx((k,))
        x0 = math.sqrt(1 + k / Q)
        assert abs(th.f(x0, eps=eps, mu=math.inf, beta0=beta0, theory=theory)) < 1e-13


@pytest.mark.parametrize("theory", th.THEORIES)
@pytest.mark.parametrize("eps,mu,beta0", [(0.97, 0.092, 0.44), (0.9, 0.15, 0.5), (0.5, 1.0, -0.5)])
def test_rough_convergence(theory: str, eps: float, mu: float, beta0: float) -> None:
    """Section 3.3 / fig. DataSodaLimeGlass: from R0 = 0 the ratio R/T tends to the smallest zero of
    f (eq. asymratio8d) and T decays like tau^-2."""
    a = th.asymptote(eps=eps, mu=mu, beta0=beta0, theory=theory)
    assert a.reached == "constant_ratio" and a.ratio == a.zeros[0]
    c = th.curve(eps=eps, mu=mu, beta0=beta0, tau=[1e11, 1e12, 1e20], theory=theory)
    assert c.R[1] / c.T[1] == pytest.approx(a.ratio, rel=1e-4)
    assert c.R[2] / c.T[2] == pytest.approx(a.ratio, rel=1e-9)
    assert math.log(c.T[1] / c.T[0]) / math.log(10) == pytest.approx(-2, abs=1e-6)


def test_smooth_phase() -> None:
    """Fig. dataEP0:30MU0:20B0:50 (eps 0.3, mu 0.2, beta0 0.5): R tends to a constant and
    d ln T / d ln tau -> -2 (smooth phase)."""
    for theory in th.THEORIES:
        assert th.asymptote(eps=0.3, mu=0.2, beta0=0.5, theory=theory).phase == "smooth"
        c = th.curve(eps=0.3, mu=0.2, beta0=0.5, tau=[1e10, 1e11, 1e12], theory=theory)
        assert c.R[2] / c.R[1] == pytest.approx(1, abs=1e-7)
        assert c.R[2] > 1e-3
        assert math.log(c.T[2] / c.T[1]) / math.log(10) == pytest.approx(-2, abs=1e-6)


def test_intermediate_phase_initial_condition() -> None:
    """Section 3.3, text after fig. FunktionGvonX: with two zeros the smaller one is reached if
    R(0)/T(0) is below the larger one; above it the rotational energy survives."""
    kw = dict(eps=0.9, mu=0.1, beta0=0.5)
    k1, k2 = th.zeros(**kw)
    for r0, expect in ((0.0, k1), (0.5 * (k1 + k2), k1), (1.5 * k2, None)):
        a = th.asymptote(R0=r0, **kw)
        assert a.phase == "intermediate" and a.ratio == expect
        c = th.curve(tau=[1e11, 1e12, 1e20], R0=r0, **kw)
        if expect is None:
            assert a.reached == "surviving_rotation"
            assert c.R[2] / c.R[1] == pytest.approx(1, abs=1e-6) and c.R[2] > 1e-4
        else:
            assert c.R[2] / c.T[2] == pytest.approx(expect, rel=1e-9)


def test_roughness_floor_decay() -> None:
    """Fig. DifferentBetamins (eps 0.3, mu 0.2, beta0 0.5): any beta_min > -1 makes R decay after a
    plateau that lasts longer the closer beta_min is to -1; beta_min = beta0 is constant beta."""
    kw = dict(eps=0.3, mu=0.2, beta0=0.5, theory="consistent")
    tau = np.logspace(0, 12, 25)
    onset = []
    for bm in (-0.9, -0.95, -0.99):
        R = th.curve(tau=tau, beta_min=bm, **kw).R
        assert R[-1] < 1e-10 * R.max()
        onset.append(tau[np.argmax(R < 0.1 * R[4])])
    assert onset[0] < onset[1] < onset[2]
    flat = th.curve(tau=tau, beta_min=0.5, **kw)
    inf = th.curve(eps=0.3, mu=math.inf, beta0=0.5, tau=tau, theory="consistent")
    np.testing.assert_allclose(flat.T, inf.T, rtol=1e-8)
    np.testing.assert_allclose(flat.R, inf.R, rtol=1e-8)


# ----------------------------------------------------------------------------- f(x) and rhs
@pytest.mark.parametrize("theory", th.THEORIES)
def test_f_is_constant_ratio_condition(theory: str) -> None:
    """NOTES item 2: f of eq. (asymratio8d) (with eta) is exactly the constant-ratio condition of
    (dgl1): k dT/dtau - dR/dtau = T^{3/2} (k/2) f(x), k = q (x^2 - 1); random parameters."""
    rng = np.random.default_rng(20000)
    for _ in range(300):
        eps, beta0, q = rng.uniform(0, 1), rng.uniform(-0.999, 1), rng.uniform(0.05, 1)
        mu = math.inf if rng.uniform() < 0.1 else 10 ** rng.uniform(-3, 2)
        x = 1 + 10 ** rng.uniform(-6, 5, size=8)
        T = 10 ** rng.uniform(-6, 0)
        k = q * (x - 1) * (x + 1)  # x - 1 is exact for x in [1, 2] (Sterbenz)
        dT, dR = th.rhs(T, k * T, eps=eps, mu=mu, beta0=beta0, q=q, theory=theory)
        fx = th.f(x, eps=eps, mu=mu, beta0=beta0, q=q, theory=theory)
        eta = q * (1 + beta0) / (2 * (1 + q))
        scale = 1 + np.abs(fx) + 2 * eta**2 / (q * q * (x * x - 1))
        assert np.all(np.abs(2 * (k * dT - dR) / (k * T**1.5) - fx) <= 1e-12 * scale)
        assert np.all(th.g(x, eps=eps, mu=mu, beta0=beta0, q=q, theory=theory) == x * fx)


def test_f_limits() -> None:
    """Eqs. (limiteins), (limitunendlich): f -> -inf as x -> 1; f(inf) = (1+eps)^2 mu^2 - (1-eps^2)/2
    (paper) and half the first term (consistent, NOTES item 1)."""
    kw = dict(eps=0.6, mu=0.3, beta0=0.2)
    assert th.f(1 + 1e-9, **kw) < -1e3
    lim = (1.6 * 0.3) ** 2 - (1 - 0.36) / 2
    assert th.f(1e11, **kw) == pytest.approx(lim, abs=1e-9)
    assert th.f(1e11, theory="consistent", **kw) == pytest.approx(lim - (1.6 * 0.3) ** 2 / 2, abs=1e-9)


@pytest.mark.parametrize("theory", th.THEORIES)
def test_number_of_zeros(theory: str) -> None:
    """Section 3.3, fig. FunktionGvonX: f has no zero below mu1, two between mu1 and mu2, one above."""
    for eps in (0.1, 0.5, 0.9, 0.97):
        for beta0 in (-0.9, 0.0, 0.5, 1.0):
            m1, m2 = th.mu1(eps=eps, beta0=beta0, theory=theory), th.mu2(eps=eps, theory=theory)
            cases = [(0.5 * m1, 0), (m1 * (1 - 1e-6), 0), (m1 * (1 + 1e-6), 2),
                     ((m1 + m2) / 2, 2), (m2 * (1 - 1e-6), 2), (m2 * (1 + 1e-6), 1), (2 * m2, 1)]
            for mu, count in cases:
                zs = th.zeros(eps=eps, mu=mu, beta0=beta0, theory=theory)
                assert len(zs) == count, (eps, beta0, mu, zs)
                assert list(zs) == sorted(zs)
                x0 = np.sqrt(1 + np.array(zs) / Q)
                assert np.all(np.abs(th.f(x0, eps=eps, mu=mu, beta0=beta0, theory=theory)) < 1e-9)


# ----------------------------------------------------------------------------- Gaussian average
def _gaussian_pairs(
    rng: np.random.Generator, T: float, Rrot: float, chunk: int
) -> tuple[np.ndarray, ...]:
    """chunk pairs from the Gaussian HCS state (eq. hcs), a = m = 1, I = q/4: v1, v2 ~ N(0, T),
    w1, w2 ~ N(0, R/I) per component, and a contact normal n uniform on the unit sphere."""
    inertia = Q / 4
    v1, v2 = rng.normal(0, math.sqrt(T), (2, chunk, 3))
    w1, w2 = rng.normal(0, math.sqrt(Rrot / inertia), (2, chunk, 3))
    nv = rng.normal(size=(chunk, 3))
    nv /= np.linalg.norm(nv, axis=1, keepdims=True)
    return nv, v1, v2, w1, w2


Rule = Callable[..., tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]


def _numpy_rule(nv: np.ndarray, v1: np.ndarray, v2: np.ndarray, w1: np.ndarray, w2: np.ndarray,
                *, eps: float, mu: float, beta0: float, beta_min: float) -> tuple[np.ndarray, ...]:
    """Eq. (Deltas) with beta(gamma) of eqs. (betagamma), (betax) and the floor, transcribed
    independently of the kernel (every pair is treated as approaching; the flux weight of the
    others is 0)."""
    v12 = v1 - v2
    vn = np.einsum("ij,ij->i", nv, v12)
    g = v12 + 0.5 * np.cross(nv, w1 + w2)
    gn = np.einsum("ij,ij->i", nv, g)
    gt = g - gn[:, None] * nv
    cot = gn / np.linalg.norm(gt, axis=1)
    b_star = -1 - (1 + Q) / Q * (1 + eps) * mu * cot
    b = np.maximum(beta_min, np.minimum(beta0, b_star))
    eta = (Q * (1 + b) / (2 * (1 + Q)))[:, None]
    dv = -(1 + eps) / 2 * vn[:, None] * nv - eta * gt
    dw = 2 * eta / Q * np.cross(nv, g)
    return v1 + dv, v2 - dv, w1 + dw, w2 + dw


def _kernel_rule(nv: np.ndarray, v1: np.ndarray, v2: np.ndarray, w1: np.ndarray, w2: np.ndarray,
                 *, eps: float, mu: float, beta0: float, beta_min: float) -> tuple[np.ndarray, ...]:
    """The kernel's own rg_collide through the binding, on the approaching pairs only (it leaves
    the others unchanged, and their flux weight is 0 anyway)."""
    out = [a.copy() for a in (v1, v2, w1, w2)]
    on = np.einsum("ij,ij->i", nv, v1 - v2) < 0
    *after, _ = collide_many(nv[on], v1[on], v2[on], w1[on], w2[on], eps=eps, mu=mu,
                             beta0=beta0, q=Q, beta_min=beta_min)
    for a, b in zip(out, after):
        a[on] = b
    return out[0], out[1], out[2], out[3]


def _monte_carlo(
    T: float, Rrot: float, eps: float, mu: float, beta0: float, beta_min: float, seed: int,
    n: int = 1_000_000, chunk: int = 250_000, rule: Rule = _numpy_rule,
) -> tuple[float, float, float, float]:
    """Flux-weighted Gaussian average of a collision rule (default: ``_numpy_rule``):
        dT/dtau = (sqrt(T)/4) <(n.v12)_- dE_tr> / <(n.v12)_->,  dR/dtau likewise with dE_rot,
    over ``_gaussian_pairs``, with (x)_- = max(-x, 0), dE_tr = sum over the pair of
    (|v'|^2 - |v|^2)/2 and dE_rot = sum of I (|w'|^2 - |w|^2)/2 (nu = 1, a = m = 1; the
    normalisation is Haff's law, ``test_monte_carlo_haff_normalisation``).  Returns
    (dT/dtau, its standard error, dR/dtau, its standard error)."""
    rng = np.random.default_rng(seed)
    inertia = Q / 4
    sums = np.zeros((2, 5))  # per quantity: sum of w, w d, w^2, w^2 d, w^2 d^2 (w: flux weight)
    for _ in range(n // chunk):
        nv, v1, v2, w1, w2 = _gaussian_pairs(rng, T, Rrot, chunk)
        weight = np.maximum(-np.einsum("ij,ij->i", nv, v1 - v2), 0.0)
        u1, u2, x1, x2 = rule(nv, v1, v2, w1, w2, eps=eps, mu=mu, beta0=beta0, beta_min=beta_min)
        d_tr = 0.5 * np.sum(u1**2 - v1**2 + u2**2 - v2**2, axis=1)
        d_rot = 0.5 * inertia * np.sum(x1**2 - w1**2 + x2**2 - w2**2, axis=1)
        w2_ = weight * weight
        for i, d in enumerate((d_tr, d_rot)):
            sums[i] += [weight.sum(), (weight * d).sum(), w2_.sum(), (w2_ * d).sum(),
                        (w2_ * d * d).sum()]
    out = []
    for sw, swd, sw2, sw2d, sw2d2 in sums:
        mean = swd / sw  # ratio estimator; its variance is sum w^2 (d - mean)^2 / (sum w)^2
        se = math.sqrt(max(sw2d2 - 2 * mean * sw2d + mean**2 * sw2, 0.0)) / sw
        out += [math.sqrt(T) * mean / 4, math.sqrt(T) * se / 4]
    return out[0], out[1], out[2], out[3]


MC_CASES = [  # T, R, eps, mu, beta0, beta_min
    (1.0, 0.5, 0.9, 0.1, 0.5, -1.0),
    (0.7, 1.4, 0.3, 0.2, 0.5, -1.0),
    (1.0, 2.0, 0.3, 0.2, 0.5, -0.5),
    (0.5, 0.3, 0.8, 0.05, 1.0, -0.7),
]


@pytest.mark.parametrize("case", MC_CASES)
def test_consistent_rhs_is_gaussian_average(case: tuple[float, ...]) -> None:
    """NOTES item 1: the consistent (dgl1) (and its beta_min quadrature) equals a Monte Carlo average
    of eq. (Deltas) over the Gaussian state (eq. hcs) within 4 standard errors; the printed
    translational equation does not (finite mu, no floor); the rotational one does."""
    T, R, eps, mu, beta0, beta_min = case
    mc_t, se_t, mc_r, se_r = _monte_carlo(T, R, eps, mu, beta0, beta_min, seed=7)
    kw = dict(eps=eps, mu=mu, beta0=beta0, beta_min=beta_min)
    d_t, d_r = th.rhs(T, R, theory="consistent", **kw)
    assert abs(d_t - mc_t) < 4 * se_t and abs(d_r - mc_r) < 4 * se_r
    if beta_min == -1.0:
        p_t, p_r = th.rhs(T, R, eps=eps, mu=mu, beta0=beta0, theory="paper")
        assert abs(p_t - mc_t) > 10 * se_t
        assert p_r == d_r


KERNEL_MC_CASES = [  # T, R, eps, mu, beta0, beta_min: R/T = 0.5 without and 0.6 with a floor
    (1.0, 0.5, 0.9, 0.1, 0.5, -1.0),
    (0.5, 0.3, 0.8, 0.05, 1.0, -0.7),
]


@pytest.mark.parametrize("case", KERNEL_MC_CASES)
def test_consistent_rhs_is_average_of_kernel_rule(case: tuple[float, ...]) -> None:
    """Issue 3: the consistent (dgl1) is the Gaussian average of the KERNEL's own collision rule
    (binding.collide_many -> rg_collide), not only of a transcription of eq. (Deltas):
        dT/dtau = (sqrt(T)/4) <(n.v12)_- dE_tr> / <(n.v12)_->  = th.rhs(T, R, "consistent")[0],
        dR/dtau = (sqrt(T)/4) <(n.v12)_- dE_rot> / <(n.v12)_-> = th.rhs(T, R, "consistent")[1],
    over the Gaussian state of eq. (hcs) (``_monte_carlo`` with ``rule=_kernel_rule``), within 4
    Monte Carlo standard errors.  Without a floor the printed translational equation ("paper") is
    off by more than 10 standard errors (its rotational one is the consistent one); with
    beta_min > -1 the quadrature of the floor is needed: the floorless equations are off by more
    than 10 standard errors in both."""
    T, R, eps, mu, beta0, beta_min = case
    mc_t, se_t, mc_r, se_r = _monte_carlo(T, R, eps, mu, beta0, beta_min, seed=13,
                                          rule=_kernel_rule)
    kw = dict(eps=eps, mu=mu, beta0=beta0)
    d_t, d_r = th.rhs(T, R, theory="consistent", beta_min=beta_min, **kw)
    assert abs(d_t - mc_t) < 4 * se_t and abs(d_r - mc_r) < 4 * se_r
    if beta_min == -1.0:
        p_t, p_r = th.rhs(T, R, theory="paper", **kw)
        assert abs(p_t - mc_t) > 10 * se_t and p_r == d_r
    else:
        f_t, f_r = th.rhs(T, R, theory="consistent", **kw)
        assert abs(f_t - mc_t) > 10 * se_t and abs(f_r - mc_r) > 10 * se_r


def test_monte_carlo_haff_normalisation() -> None:
    """Haff's law normalisation: smooth spheres give dT/dtau = -T^{3/2} (1-eps^2)/4 in the MC too."""
    mc_t, se_t, mc_r, se_r = _monte_carlo(0.8, 0.4, 0.6, 0.0, 0.5, -1.0, seed=3, n=500_000)
    assert abs(mc_t + 0.8**1.5 * 0.64 / 4) < 4 * se_t and mc_r == 0.0


def test_quadrature_reproduces_closed_form() -> None:
    """theory_average: the impact-angle quadrature of the collision rule with beta(gamma) from
    eqs. (betagamma), (betax) and beta_min = -1 reproduces the consistent (dgl1) to ~1e-10."""
    rng = np.random.default_rng(11)
    for _ in range(50):
        eps, beta0 = rng.uniform(0, 1), rng.uniform(-0.99, 1)
        mu = 10 ** rng.uniform(-3, 2)
        k = 10 ** rng.uniform(-4, 4, size=5)
        kw = dict(eps=eps, mu=mu, beta0=beta0, q=Q)
        zeta0 = math.tan(th.gamma0(**kw) - math.pi / 2)

        def eta(z: np.ndarray, kw: dict = kw) -> np.ndarray:
            return Q * (1 + th.beta(np.pi / 2 + np.arctan(z), **kw)) / (2 * (1 + Q))

        a, b = gaussian_rates(k, eps=eps, q=Q, eta_of_zeta=eta, kinks=(zeta0,))
        d_t, d_r = th.rhs(1.0, k, theory="consistent", **kw)
        np.testing.assert_allclose(-a, d_t, rtol=1e-10, atol=1e-14)
        assert np.all(np.abs(b - d_r) <= 1e-10 * np.abs(d_r) + 1e-14 * (1 + k))


# ----------------------------------------------------------------------------- small mu
def test_small_mu_expansion_matches_rhs() -> None:
    """Section 3.3 (gamma0 = pi - delta): the expanded equations are the mu -> 0 limit of (dgl1),
    with relative deviations O(delta)."""
    T, R = 0.3, 0.8
    for mu in (1e-2, 1e-3, 1e-4):
        exp = th.small_mu_expansion(eps=0.5, mu=mu, beta0=0.4)
        e_t, e_r = exp.rates(T, R)
        for theory in th.THEORIES:
            d_t, d_r = th.rhs(T, R, eps=0.5, mu=mu, beta0=0.4, theory=theory)
            assert abs(d_r / e_r - 1) < 3 * exp.delta
            assert abs(d_t / e_t - 1) < 3 * exp.delta


def test_small_mu_coefficient_corrected() -> None:
    """NOTES item 4: sqrt(R) = const + C/tau with C = 4 pi delta (1+beta0) sqrt(q)/((1+q)(1-eps^2)^2)
    (4, not the printed 8), checked against the integrated (dgl1)."""
    exp = th.small_mu_expansion(eps=0.3, mu=1e-3, beta0=0.5)
    c = th.curve(eps=0.3, mu=1e-3, beta0=0.5, tau=[1e4, 1e7], R0=1.0)
    measured = (math.sqrt(c.R[0]) - math.sqrt(c.R[1])) / (1e-4 - 1e-7)
    assert measured == pytest.approx(exp.coefficient, rel=0.02)


# ----------------------------------------------------------------------------- validation
BAD: list[tuple[Callable[..., object], dict, str]] = [
    (th.gamma0, dict(eps=1.5, mu=0.1, beta0=0.5), "eps"),
    (th.gamma0, dict(eps=float("nan"), mu=0.1, beta0=0.5), "eps"),
    (th.gamma0, dict(eps="a", mu=0.1, beta0=0.5), "eps"),
    (th.gamma0, dict(eps=0.5, mu=-0.1, beta0=0.5), "mu"),
    (th.gamma0, dict(eps=0.5, mu=0.1, beta0=1.5), "beta0"),
    (th.gamma0, dict(eps=0.5, mu=0.1, beta0=0.5, q=0.0), "q"),
    (th.gamma0, dict(eps=0.5, mu=0.1, beta0=0.5, q=1.5), "q"),
    (th.beta, dict(gamma=1.0, eps=0.5, mu=0.1, beta0=0.5), "gamma"),
    (th.beta, dict(gamma=2.0, eps=0.5, mu=0.1, beta0=0.5, beta_min=0.6), "beta_min"),
    (th.beta, dict(gamma=2.0, eps=0.5, mu=0.1, beta0=0.5, beta_min=-1.5), "beta_min"),
    (th.rhs, dict(T=0.0, R=0.1, eps=0.5, mu=0.1, beta0=0.5), "T"),
    (th.rhs, dict(T=1.0, R=-0.1, eps=0.5, mu=0.1, beta0=0.5), "R"),
    (th.rhs, dict(T=1.0, R=0.1, eps=0.5, mu=0.1, beta0=0.5, theory="x"), "theory"),
    (th.rhs, dict(T=1.0, R=0.1, eps=0.5, mu=0.1, beta0=0.5, beta_min=-0.5), "beta_min"),
    (th.curve, dict(eps=0.5, mu=0.1, beta0=0.5, R0=-1.0), "R0"),
    (th.curve, dict(eps=0.5, mu=0.1, beta0=0.5, tau=[-1.0, 2.0]), "tau"),
    (th.curve, dict(eps=0.5, mu=0.1, beta0=0.5, tau=[2.0, 1.0]), "tau"),
    (th.curve, dict(eps=0.5, mu=0.1, beta0=0.5, tau=[1.0, math.inf]), "tau"),
    (th.curve, dict(eps=0.5, mu=0.1, beta0=0.5, tau_max=math.inf), "tau_max"),
    (th.curve, dict(eps=0.5, mu=0.1, beta0=0.5, tau_min=0.0), "tau_min"),
    (th.curve, dict(eps=0.5, mu=0.1, beta0=0.5, n=1), "n"),
    (th.f, dict(x=1.0, eps=0.5, mu=0.1, beta0=0.5), "x"),
    (th.g, dict(x=[2.0, 0.5], eps=0.5, mu=0.1, beta0=0.5), "x"),
    (th.mu1, dict(eps=0.5, beta0=-2.0), "beta0"),
    (th.mu1, dict(eps=0.5, beta0=0.5, q=-1.0), "q"),
    (th.mu2, dict(eps=-0.1), "eps"),
    (th.mu2, dict(eps=0.5, theory="Paper"), "theory"),
    (th.zeros, dict(eps=0.5, mu=math.nan, beta0=0.5), "mu"),
    (th.asymptote, dict(eps=0.5, mu=0.1, beta0=0.5, R0=-1.0), "R0"),
    (th.phase_diagram, dict(beta0=0.5, eps=[0.5, 1.2]), "eps"),
    (th.small_mu_expansion, dict(eps=1.0, mu=0.01, beta0=0.5), "eps"),
]


@pytest.mark.parametrize("fun,kwargs,name", BAD)
def test_input_validation(fun: Callable[..., object], kwargs: dict, name: str) -> None:
    """Every bad parameter raises ValueError whose message starts with the parameter's name."""
    with pytest.raises(ValueError, match=rf"^{name} "):
        fun(**kwargs)


@pytest.mark.parametrize("fun,kwargs,name", BAD)
def test_input_errors_name_the_field_and_what_is_allowed(
        fun: Callable[..., object], kwargs: dict, name: str) -> None:
    """The theory's checks raise the service's one error type: the field and the allowed
    range travel with it (the API answers them as they are)."""
    with pytest.raises(InputError) as info:
        fun(**kwargs)
    assert info.value.field == name and info.value.allowed


# ----------------------------------------------------------------------------- huge finite mu
HUGE_MU = (1e200, 1e308, sys.float_info.max)


@pytest.mark.parametrize("theory", th.THEORIES)
@pytest.mark.parametrize("mu", HUGE_MU)
def test_huge_finite_mu_is_the_infinite_mu_limit(theory: str, mu: float) -> None:
    """Issue 11 item 1: eq. (gamma0x) gives zeta0 = |cot gamma0| <= 1/mu, which enters (dgl1) and
    (asymratio8d) only through 1 + O(zeta0^2): above mu ~ 1e154 (where mu^2 overflowed) every
    function equals its mu = inf value, including the closed-form ratio of eq. (asymratioMARTINx)."""
    big = dict(eps=0.9, mu=mu, beta0=0.5)
    inf = dict(big, mu=math.inf)
    assert th.gamma0(**big) == th.gamma0(**inf) == math.pi / 2
    gamma = np.linspace(math.pi / 2, math.pi, 9)[1:]  # grazing gamma = pi/2: the next test
    np.testing.assert_array_equal(th.beta(gamma, **big), th.beta(gamma, **inf))
    assert th.rhs(1.0, 0.3, **big, theory=theory) == pytest.approx(
        th.rhs(1.0, 0.3, **inf, theory=theory), rel=1e-15)
    x = np.array([1.0 + 1e-9, 1.5, 3.0, 1e3, 1e9])
    np.testing.assert_allclose(th.g(x, **big, theory=theory), th.g(x, **inf, theory=theory),
                               rtol=1e-15)
    a_big, a_inf = th.asymptote(**big, theory=theory), th.asymptote(**inf, theory=theory)
    assert (a_big.phase, a_big.reached, a_big.mu1, a_big.mu2) == \
        (a_inf.phase, a_inf.reached, a_inf.mu1, a_inf.mu2) == ("rough", "constant_ratio",
                                                               a_inf.mu1, a_inf.mu2)
    assert a_big.zeros == pytest.approx(a_inf.zeros, rel=1e-13)
    assert a_big.ratio == pytest.approx(a_inf.ratio, rel=1e-13)
    tau = [0.0, 1.0, 1e3, 1e8]
    c_big, c_inf = th.curve(**big, tau=tau, theory=theory), th.curve(**inf, tau=tau, theory=theory)
    np.testing.assert_allclose(c_big.T, c_inf.T, rtol=1e-12)
    np.testing.assert_allclose(c_big.R, c_inf.R, rtol=1e-12)
    assert th.small_mu_expansion(**big).delta == th.small_mu_expansion(**inf).delta
    if theory == "consistent":  # the roughness floor: quadrature of theory_average
        floor = dict(theory=theory, beta_min=-0.5)
        assert th.rhs(1.0, 0.3, **big, **floor) == pytest.approx(
            th.rhs(1.0, 0.3, **inf, **floor), rel=1e-14)
        np.testing.assert_allclose(th.curve(**big, tau=tau, **floor).R,
                                   th.curve(**inf, tau=tau, **floor).R, rtol=1e-12)


@pytest.mark.parametrize("mu", HUGE_MU)
def test_grazing_beta_of_huge_finite_mu(mu: float) -> None:
    """Eq. (betagamma) at gamma = pi/2 (grazing, no normal impulse): beta* = -1 for every finite mu,
    also where C = (1+q)/q (1+eps) mu overflows to inf (not inf * 0 = nan); the floor clips it."""
    for beta_min in (-1.0, -0.5):
        kw = dict(eps=0.9, beta0=0.5, beta_min=beta_min)
        assert th.beta(math.pi / 2, mu=mu, **kw) == th.beta(math.pi / 2, mu=1.0, **kw) == beta_min


@pytest.mark.parametrize("theory", th.THEORIES)
def test_large_mu_approaches_the_limit_monotonically(theory: str) -> None:
    """mu = 1e3, 1e6, 1e12 approach mu = inf: the distance of the stable ratio (asymratio8d) from
    eq. (asymratioMARTINx), of the rates (dgl1) and of gamma0 from pi/2 shrinks, to rounding at 1e12."""
    kw = dict(eps=0.9, beta0=0.5, theory=theory)
    limit_ratio = th.zeros(mu=math.inf, **kw)[0]
    limit_rates = np.array(th.rhs(1.0, 0.3, mu=math.inf, **kw))
    ratio_gap, rates_gap, angle_gap = [], [], []
    for mu in (1e3, 1e6, 1e12):
        ratio_gap.append(abs(th.zeros(mu=mu, **kw)[0] / limit_ratio - 1.0))
        rates_gap.append(np.max(np.abs(np.array(th.rhs(1.0, 0.3, mu=mu, **kw)) / limit_rates - 1)))
        angle_gap.append(th.gamma0(eps=0.9, mu=mu, beta0=0.5) - math.pi / 2)
    for gap in (ratio_gap, rates_gap):
        assert 1e-9 < gap[0] < 1e-5 and gap[1] < gap[0] * 1e-3 and gap[2] <= gap[1]
        assert gap[2] < 1e-14
    assert angle_gap[0] > angle_gap[1] > angle_gap[2] > 0.0
