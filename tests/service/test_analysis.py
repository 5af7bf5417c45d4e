"""analysis: late-time exponents, the asymptotic criterion, histograms, deviation, summary."""
from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from roughgas_service import analysis, theory

TAU = np.concatenate([[0.0], np.logspace(-2, 4, 61)])


def test_late_exponent_of_power_laws():
    assert analysis.late_exponent(TAU, (1 + TAU) ** -2.0) == pytest.approx(-2.0, abs=1e-3)
    assert analysis.late_exponent(TAU, 3 * TAU**0.5 + 0 * TAU) == pytest.approx(0.5)
    assert analysis.late_exponent(TAU[:3], TAU[:3]) is None  # fewer than 3 points in the decade
    assert analysis.late_exponent(TAU, np.zeros_like(TAU)) is None


@pytest.mark.parametrize("a_T, a_R, want", [
    (-2.0, -2.0, "constant_ratio"), (-2.0, -1.6, "constant_ratio"), (-2.0, 0.0, "surviving_rotation"),
    (-2.0, -1.0, "surviving_rotation"), (-2.0, -1.3, "undetermined"), (-2.0, -3.0, "undetermined"),
    (-0.2, -0.2, "undetermined"), (None, -2.0, "undetermined"), (-2.0, math.nan, "undetermined"),
])
def test_classify(a_T, a_R, want):
    assert analysis.classify(a_T, a_R) == want


def test_histograms():
    w = np.zeros((10, 3))
    w[5:, 0] = np.exp(np.arange(5))
    edges, counts, excluded = analysis.ln_abs_w_histogram(w, 4)
    assert excluded == 5 and counts.sum() == 5 and edges[0] == 0.0 and edges[-1] == 4.0
    edges, counts, excluded = analysis.speed_histogram(np.ones((6, 3)), 3)
    assert excluded == 0 and counts.sum() == 6 and edges[0] < math.sqrt(3) < edges[-1]
    edges, counts, excluded = analysis.histogram(np.array([]), 5)
    assert counts.sum() == 0 and len(edges) == 6


def test_relative_deviation():
    d = analysis.relative_deviation(np.array([1.1, 2.0, 1.0]), np.array([1.0, 0.0, 2.0]))
    assert d[0] == pytest.approx(0.1) and math.isnan(d[1]) and d[2] == -0.5


def _curves(T, R):
    n = TAU.size
    return {"tau": TAU, "T": T, "R": R, "collisions_per_particle": np.linspace(0, 50, n),
            "collisions": np.arange(n) * 10.0, "sliding": np.arange(n) * 6.0,
            "sticking": np.arange(n) * 4.0, "floored": np.zeros(n), "tc_elastic": np.zeros(n)}


def test_summary_of_the_theory_itself_has_no_deviation():
    params = {"eps": 0.9, "mu": 0.3, "beta0": 0.5, "q": 0.4, "beta_min": -1.0,
              "cohesion": 0.0, "tau_min": 0.01}
    c = theory.curve(eps=0.9, mu=0.3, beta0=0.5, tau=TAU, theory="consistent")
    s = analysis.summarize(_curves(c.T, c.R), params)
    assert s["final"]["T"] == c.T[-1] and s["counts"]["sliding"] == 6 * (TAU.size - 1)
    assert s["exponents"]["T"] == pytest.approx(-2.0, abs=0.05)
    assert s["measured"] == "constant_ratio"
    con = s["theory"]["consistent"]
    assert abs(con["deviation"]["T_max_abs"]) < 1e-9 and abs(con["deviation"]["R_final"]) < 1e-9
    assert con["reached"] == "constant_ratio" and con["agrees"] is True
    assert s["theory"]["paper"]["phase"] in ("rough", "intermediate", "smooth")


def test_surviving_rotation_and_inapplicable_theory():
    T = (1 + 0.1 * TAU) ** -2.0
    R = 0.1 + 0.0 * TAU
    params = {"eps": 0.3, "mu": 0.01, "beta0": 0.5, "cohesion": 0.5, "tau_min": 0.01}
    s = analysis.summarize(_curves(T, R), params)
    assert s["measured"] == "surviving_rotation"
    assert "cohesion" in s["theory"]["paper"]["error"]
    s = analysis.summarize(_curves(T, R), dict(params, cohesion=0.0, beta_min=-0.5))
    assert "roughness floor" in s["theory"]["paper"]["error"]
    assert "deviation" in s["theory"]["consistent"]


def test_cached_theory_curves_equal_the_computed_ones_and_are_reused():
    """The cache returns theory_curves' own curves, keyed by the parameter point and the grid:
    a replica (other seed, same point and grid) is a hit, another grid is not."""
    params = {"eps": 0.9, "mu": "inf", "beta0": 0.5, "q": 0.4, "beta_min": -1.0,
              "cohesion": 0.0, "seed": 1}
    tau = np.array([0.0, 1.0, 10.0, 100.0])
    fresh = analysis.theory_curves(params, tau)
    before = analysis._theory_curves_of.cache_info()
    cached = analysis.cached_theory_curves(params, tau)
    for name in analysis.THEORIES:
        np.testing.assert_array_equal(cached[name]["T"], fresh[name]["T"])
        np.testing.assert_array_equal(cached[name]["R"], fresh[name]["R"])
    again = analysis.cached_theory_curves(dict(params, seed=2), tau)
    assert again is cached
    assert analysis._theory_curves_of.cache_info().hits == before.hits + 1
    other = analysis.cached_theory_curves(params, tau[:3])
    assert other is not cached and len(other["paper"]["T"]) == 3


def test_the_theory_beside_a_stored_curve_is_the_stored_one():
    """stored_theory reads back exactly what theory_columns stored beside a curve; a theory
    without a stored curve carries the summary's reason (inapplicable, or the analysis failed)."""
    params = {"eps": 0.9, "mu": 0.3, "beta0": 0.5, "q": 0.4, "beta_min": -1.0,
              "cohesion": 0.0, "tau_min": 0.01}
    curves = _curves(*theory.curve(eps=0.9, mu=0.3, beta0=0.5, tau=TAU))
    computed = analysis.theory_curves(params, TAU)
    stored = dict(curves, **analysis.theory_columns(computed))
    assert set(stored) - set(curves) == {"theory.paper.T", "theory.paper.R",
                                         "theory.consistent.T", "theory.consistent.R"}
    back = analysis.stored_theory(stored, analysis.summarize(curves, params, computed))
    for name in analysis.THEORIES:
        np.testing.assert_array_equal(back[name]["T"], computed[name]["T"])
        np.testing.assert_array_equal(back[name]["R"], computed[name]["R"])
    cohesive = dict(params, cohesion=0.5)
    computed = analysis.theory_curves(cohesive, TAU)
    stored = dict(curves, **analysis.theory_columns(computed))
    back = analysis.stored_theory(stored, analysis.summarize(curves, cohesive, computed))
    assert "cohesion" in back["paper"]["error"] and "cohesion" in back["consistent"]["error"]
    failed = analysis.stored_theory(curves, {"error": "summary failed: OverflowError: x"})
    assert all(failed[n] == {"error": "summary failed: OverflowError: x"}
               for n in analysis.THEORIES)
    assert "no theory curve" in analysis.stored_theory(curves, None)["paper"]["error"]
    assert tuple(curves) == analysis.CURVE_FIELDS


# ------------------------------------------------------------------------- agreement (issue 14)
def _count_curves(tau: np.ndarray, T: np.ndarray, R: np.ndarray) -> dict[str, np.ndarray]:
    n = tau.size
    return {"tau": tau, "T": T, "R": R, "collisions_per_particle": tau.copy(),
            "collisions": np.arange(n) * 10.0, "sliding": np.zeros(n),
            "sticking": np.zeros(n), "floored": np.zeros(n), "tc_elastic": np.zeros(n)}


ROUGH = {"eps": 0.97, "mu": "inf", "beta0": 0.44, "q": 0.4, "beta_min": -1.0, "cohesion": 0.0,
         "tau_min": 0.01}


def test_agrees_ignores_the_first_collisions():
    """A run to tau = 5 whose R/T builds up during the first collision per particle (R/T ~ tau^3
    for tau < 1) and is constant after it, T decaying as (1 + tau)^-2: the constant ratio that
    both theories predict for rough spheres (eps 0.97, mu inf, beta0 0.44).  Fitted over the
    whole last decade, [0.5, 5], the build-up reads as surviving rotation; the summary fits
    [1, 5] (AGREES_CRITERION) and agrees."""
    tau = np.concatenate([[0.0], np.logspace(-2, np.log10(5.0), 40)])
    T = (1 + tau) ** -2.0
    R = T * 0.3 * np.minimum(tau, 1.0) ** 3
    whole_decade = analysis.classify(analysis.late_exponent(tau, T), analysis.late_exponent(tau, R))
    assert whole_decade == "surviving_rotation"
    s = analysis.summarize(_count_curves(tau, T, R), ROUGH)
    assert s["exponents"]["window"] == [1.0, pytest.approx(5.0)]
    assert s["exponents"]["T"] == pytest.approx(s["exponents"]["R"], abs=1e-9)
    assert s["measured"] == "constant_ratio"
    assert s["theory"]["paper"]["agrees"] is True and s["theory"]["consistent"]["agrees"] is True
    assert s["verdict"] == {"theory": "consistent", "agrees": True, "measured": "constant_ratio",
                            "reached": "constant_ratio"}
    early = analysis.summarize(_count_curves(tau[tau < 0.9], T[tau < 0.9], R[tau < 0.9]), ROUGH)
    assert early["measured"] == "undetermined" and early["verdict"]["agrees"] is None
    assert early["theory"]["consistent"]["agrees"] is None  # no sample after tau = 1


def test_the_verdict_is_the_consistent_theory_unless_told_paper():
    """At eps 0.9, beta0 0.5, mu 0.1 the theories differ: the paper's mu1 = 0.0851 puts mu in
    its intermediate phase (a constant ratio from R(0) = 0), the consistent mu1 = 0.1024 in the
    smooth phase (rotation survives).  A run whose R stays constant while T follows Haff's law
    agrees with the consistent theory only; the verdict follows the reference theory."""
    tau = np.concatenate([[0.0], np.logspace(-2, 4, 61)])
    T, R = (1 + tau) ** -2.0, np.full(tau.size, 0.05)
    params = dict(ROUGH, eps=0.9, mu=0.1, beta0=0.5)
    s = analysis.summarize(_count_curves(tau, T, R), params)
    assert s["measured"] == "surviving_rotation"
    assert s["theory"]["consistent"]["agrees"] is True and s["theory"]["paper"]["agrees"] is False
    assert s["verdict"]["theory"] == analysis.DEFAULT_THEORY == "consistent"
    assert s["verdict"]["agrees"] is True and s["verdict"]["reached"] == "surviving_rotation"
    p = analysis.summarize(_count_curves(tau, T, R), params, reference="paper")["verdict"]
    assert p == {"theory": "paper", "agrees": False, "measured": "surviving_rotation",
                 "reached": "constant_ratio"}
    cohesive = analysis.summarize(_count_curves(tau, T, R), dict(params, cohesion=0.5))
    assert cohesive["verdict"]["agrees"] is None and "cohesion" in cohesive["verdict"]["error"]
    with pytest.raises(ValueError):
        analysis.summarize(_count_curves(tau, T, R), params, reference="other")


@pytest.mark.parametrize("mu", [1e200, 1e308, sys.float_info.max])
def test_summary_of_huge_finite_mu_is_the_infinite_mu_summary(mu):
    """Issue 11 item 1: a job with mu = 1e200 ended as "summary failed: OverflowError"; its summary
    (phase, ratio of eq. asymratioMARTINx, theory curves, deviations) is the mu = inf one."""
    params = {"eps": 0.9, "mu": "inf", "beta0": 0.5, "q": 0.4, "beta_min": -1.0,
              "cohesion": 0.0, "tau_min": 0.01}
    c = theory.curve(eps=0.9, mu=math.inf, beta0=0.5, tau=TAU, theory="consistent")
    want = analysis.summarize(_curves(c.T, c.R), params)
    got = analysis.summarize(_curves(c.T, c.R), dict(params, mu=mu))
    for name in analysis.THEORIES:
        g, w = got["theory"][name], want["theory"][name]
        assert "asymptote_error" not in g and "error" not in g
        assert (g["phase"], g["reached"], g["agrees"], g["mu1"], g["mu2"]) == \
            (w["phase"], w["reached"], w["agrees"], w["mu1"], w["mu2"])
        assert g["ratio"] == pytest.approx(w["ratio"], rel=1e-13)
        assert g["final_T"] == pytest.approx(w["final_T"], rel=1e-12)
        assert g["final_R"] == pytest.approx(w["final_R"], rel=1e-12)
        for key, value in w["deviation"].items():
            assert g["deviation"][key] == pytest.approx(value, rel=1e-9, abs=1e-12)
    huge = analysis.theory_curves(dict(params, mu=mu), TAU)
    for name, curves in analysis.theory_curves(params, TAU).items():
        np.testing.assert_allclose(huge[name]["R"], curves["R"], rtol=1e-12)
