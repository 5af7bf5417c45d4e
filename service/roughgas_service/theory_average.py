"""Gaussian (HCS) average of the collision rule, eq. (Deltas), for an arbitrary beta(gamma).

This is the derivation behind the ``consistent`` theory and its roughness floor ``beta_min``
(NOTES.md item 1; section 4 of the paper has simulations but no theory for the floor).

Conventions (NOTES.md): diameter a = 1, m = 1, I = q/4, eta(gamma) = q (1 + beta(gamma)) / (2 (1 + q)),
g_n = n.v12 < 0, g_t = g - (n.g) n, zeta = |cot gamma| = |g_n| / |g_t|.

Energy changes of one collision (pair), exact consequences of eq. (Deltas):

    dE_tr  = -(1 - eps^2)/4 g_n^2 - eta g_t.v12_t + eta^2 g_t^2
    dE_rot = -eta g_t.(g_t - v12_t) + eta^2 g_t^2 / q

In the Gaussian state (eq. hcs) g_n has variance 2T, g_t is a 2-d Gaussian of variance
2T(1 + r) per component (r = T_rot / (q T_tr)), independent of g_n, and
E[v12_t | g_t] = g_t / (1 + r).  Collisions are weighted by the flux |g_n| Theta(-g_n), so
|g_n| / sqrt(2T) and |g_t| / sqrt(2T(1 + r)) are independent Rayleigh variables.  In polar
coordinates (|g_n| ~ rho cos phi, |g_t| ~ rho sin phi) the radial integral is elementary and

    <eta^n g_t^2> = 16 T (1 + r) J_n,   J_n = int_0^{pi/2} eta(cot(phi)/sqrt(1 + r))^n cos(phi) sin^3(phi) dphi,

since zeta = cot(phi) / sqrt(1 + r).  With the collision frequency omega_E = (3/4) nu sqrt(T) and
(3/2) dT/dt = (omega_E / 2) <dE_tr> (likewise for T_rot), in reduced units (nu = 1):

    dT/dtau = -T^{3/2} A,   A = (1 - eps^2)/4 + 4 J_1 - 4 (1 + r) J_2
    dR/dtau = +T^{3/2} B,   B = 4 (1 + r) J_2 / q - 4 r J_1.

For the piecewise beta of eq. (betax) with the floor, the integrand is smooth between the kinks of
eta(zeta), so Gauss-Legendre on each piece is exact to round-off.  For beta_min = -1 the integrals
are elementary: 4 J_1 = (eta0/2) S and 4 (1 + r) J_2 = eta0^2 (1 + r) / (1 + r cos^2 gamma0), which is
(dgl1) with the eta0^2 factor of NOTES.md item 1 (the rotational equation is exactly as printed).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(24)


def gaussian_rates(
    k: NDArray[np.float64],
    *,
    eps: float,
    q: float,
    eta_of_zeta: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    kinks: Sequence[float],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return (A, B) with dT/dtau = -T^{3/2} A and dR/dtau = T^{3/2} B at the ratios k = R/T.

    ``eta_of_zeta`` maps zeta = |cot gamma| >= 0 to eta; ``kinks`` are the zeta values where it is
    not smooth (quadrature breakpoints; zeta = 0 and inf need not be listed).
    """
    k = np.asarray(k, dtype=float)
    r = k.reshape(-1, 1) / q
    p = np.sqrt(1.0 + r)
    # phi = arccot(p zeta): zeta = inf -> 0, zeta = 0 -> pi/2.
    cuts = [np.arctan2(1.0, p * z) for z in kinks if 0.0 < z < np.inf]
    edges = np.sort(
        np.concatenate([np.zeros_like(p), *cuts, np.full_like(p, np.pi / 2)], axis=1), axis=1
    )
    lo, hi = edges[:, :-1, None], edges[:, 1:, None]
    half = 0.5 * (hi - lo)
    phi = (lo + hi) * 0.5 + half * _NODES
    weight = (half * _WEIGHTS * np.cos(phi) * np.sin(phi) ** 3).reshape(len(r), -1)
    sin_phi = np.sin(phi)
    zeta = (np.cos(phi) / (p[:, :, None] * sin_phi)).reshape(len(r), -1)
    eta = eta_of_zeta(zeta)
    j1 = np.sum(weight * eta, axis=1)
    j2 = np.sum(weight * eta * eta, axis=1)
    r = r[:, 0]
    a = (1.0 - eps * eps) / 4.0 + 4.0 * j1 - 4.0 * (1.0 + r) * j2
    b = 4.0 * (1.0 + r) * j2 / q - 4.0 * r * j1
    return a.reshape(k.shape), b.reshape(k.shape)
