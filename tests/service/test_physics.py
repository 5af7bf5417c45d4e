"""Physics validation: the kernel (through the binding) against the paper's figures and the HCS
theory.  Each check has a fast variant, run by `make test`, and a slow one (N = 3250 as in the
paper, more seeds, later times), marked `slow` and run by `make validate`.  Deterministic seeds.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from roughgas_service import theory
from roughgas_service.binding import Simulation


@dataclass(frozen=True)
class Size:
    n_particles: int
    seeds: int
    tau_max: float


def replica_curves(size: Size, taus: np.ndarray, **params) -> tuple[np.ndarray, np.ndarray]:
    """T(tau) and R(tau) of each of size.seeds replicas, one row per replica (volume fraction
    0.101, R(0) = 0)."""
    T = np.zeros((size.seeds, len(taus)))
    R = np.zeros((size.seeds, len(taus)))
    for r, seed in enumerate(range(1, size.seeds + 1)):
        with Simulation(n_particles=size.n_particles, volume_fraction=0.101, seed=seed,
                        **params) as sim:
            for k, tau in enumerate(taus):
                sim.run_until(float(tau))
                obs = sim.observe()
                T[r, k] = obs.T
                R[r, k] = obs.R
    return T, R


def mean_curves(size: Size, taus: np.ndarray, **params) -> tuple[np.ndarray, np.ndarray]:
    """T(tau) and R(tau) averaged over size.seeds replicas."""
    T, R = replica_curves(size, taus, **params)
    return T.mean(axis=0), R.mean(axis=0)


def assert_follows(replicas: np.ndarray, theory_curve: np.ndarray, rtol: float) -> None:
    """The replicas' mean lies within rtol of the theory plus three standard errors of the mean
    (the replicas' spread): a model error beyond rtol fails, replica noise does not."""
    mean = replicas.mean(axis=0)
    se = replicas.std(axis=0, ddof=1) / math.sqrt(len(replicas))
    np.testing.assert_array_less(np.abs(mean - theory_curve), rtol * theory_curve + 3 * se)


def last_decade_slope(taus: np.ndarray, y: np.ndarray) -> float:
    """Least-squares d ln y / d ln tau over the last decade of tau."""
    sel = taus >= taus[-1] / 10.0
    return float(np.polyfit(np.log(taus[sel]), np.log(y[sel]), 1)[0])


SODA = dict(eps=0.97, mu=0.092, beta0=0.44)
FAST_SODA = Size(n_particles=1000, seeds=4, tau_max=1e3)
FULL_SODA = Size(n_particles=3250, seeds=4, tau_max=1e4)


@pytest.mark.parametrize("size, tol", [
    pytest.param(FAST_SODA, 0.06, id="fast"),
    pytest.param(FULL_SODA, 0.05, id="full", marks=pytest.mark.slow),
])
def test_soda_lime_glass_follows_the_consistent_theory(size: Size, tol: float) -> None:
    """Figure DataSodaLimeGlass (eps 0.97, mu 0.092, beta0 0.44): T(tau) and R(tau) of the
    simulation against eqs. (dgl1).  The simulation follows the corrected (`consistent`) theory
    of NOTES.md item 1 within tol (plus three standard errors over the replicas: at tau = 1, R is
    small and its replicas scatter by 7 % at N = 1000) at tau = 1 ... tau_max, while the printed
    (`paper`) equation overestimates T by more than 8 % from tau = 100 on: the misprint is
    visible in the data."""
    taus = np.logspace(0, math.log10(size.tau_max), int(math.log10(size.tau_max)) + 1)
    T_replicas, R_replicas = replica_curves(size, taus, **SODA)
    consistent = theory.curve(**SODA, tau=taus, theory="consistent")
    paper = theory.curve(**SODA, tau=taus, theory="paper")
    assert_follows(T_replicas, consistent.T, tol)
    assert_follows(R_replicas, consistent.R, tol)
    T = T_replicas.mean(axis=0)
    late = taus >= 100
    assert np.all(paper.T[late] / T[late] - 1 > 0.08)


SMOOTH = dict(eps=0.3, mu=0.2, beta0=0.5)


@pytest.mark.parametrize("size, late_slope, slope_tol", [
    pytest.param(Size(n_particles=500, seeds=2, tau_max=1e5), -2.0, 0.15, id="fast"),
    pytest.param(Size(n_particles=500, seeds=6, tau_max=1e6), -2.0, 0.1, id="full-small",
                 marks=pytest.mark.slow),
    pytest.param(Size(n_particles=3250, seeds=8, tau_max=1e6), -1.7, 0.3,
                 id="full-paper-size", marks=pytest.mark.slow),
])
def test_rotation_survives_in_the_smooth_phase(size: Size, late_slope: float,
                                              slope_tol: float) -> None:
    """Figure dataEP0:30MU0:20B0:50 (eps 0.3, mu 0.2, beta0 0.5): the theory predicts the smooth
    phase (no zero of f(x), eq. asymratio8d), and the simulation shows it: over the last decade
    R stays constant while T decays as tau^-2 (Haff).  At this strong inelasticity a large box
    clusters and then cools more slowly than Haff's law: the late slope of T (the replicas' mean
    of their slopes) measured -2.02 (N = 500), -1.92 (N = 1000) and at N = 3250 (the paper's size)
    -1.71 with a spread of 0.31 between replicas (12 replicas; kernels 0.2 and 0.3 alike, and
    the slowest, clustered replicas dominate a mean curve), so the paper-size check expects -1.7
    over 8 replicas (standard error 0.11) within 0.3; the rotational plateau is the same at
    every size."""
    for variant in theory.THEORIES:
        assert theory.asymptote(**SMOOTH, theory=variant).phase == "smooth"
    taus = np.logspace(0, math.log10(size.tau_max), 6 * int(math.log10(size.tau_max)) + 1)
    T_replicas, R_replicas = replica_curves(size, taus, **SMOOTH)
    slopes = [last_decade_slope(taus, T) for T in T_replicas]
    assert float(np.mean(slopes)) == pytest.approx(late_slope, abs=slope_tol)
    R = R_replicas.mean(axis=0)
    assert abs(last_decade_slope(taus, R)) < 0.05
    assert R[-1] > 0.05 * R.max()


@pytest.mark.parametrize("size", [
    pytest.param(Size(n_particles=500, seeds=1, tau_max=1e5), id="fast"),
    pytest.param(Size(n_particles=3250, seeds=8, tau_max=1e7), id="full",
                 marks=pytest.mark.slow),
])
def test_roughness_floor_ends_the_plateau(size: Size) -> None:
    """Figure DifferentBetamins (eps 0.3, mu 0.2, beta0 0.5): with a floor beta >= beta_min > -1
    the rotational energy decays again after its plateau, and the closer beta_min is to -1 the
    longer the plateau: at the last time R is larger for beta_min = -0.9 than for -0.5, and
    R decays for beta_min = -0.5 at least as tau^-1.5 over the last decade.  At N = 3250 the
    replicas scatter (slope -1.76 +- 0.42 over 12 replicas, kernels 0.2 and 0.3 alike; with 2
    replicas the check failed for half the pairs of seeds): 8 replicas."""
    taus = np.logspace(0, math.log10(size.tau_max), 6 * int(math.log10(size.tau_max)) + 1)
    _, R_long = mean_curves(size, taus, **SMOOTH, beta_min=-0.9)
    _, R_short = mean_curves(size, taus, **SMOOTH, beta_min=-0.5)
    assert R_long[-1] > 10 * R_short[-1]
    assert last_decade_slope(taus, R_short) < -1.5
    assert R_short[-1] < 1e-3 * R_short.max()
