"""boltzmann.py: which DSMC jobs are an EDMD job's reference, their combination on the job's
grid, and the split of a deviation from theory into closure (theory vs DSMC) and spatial
(DSMC vs EDMD) parts: T_sim/T_th - 1 = (1 + closure)(1 + spatial) - 1 (the module docstring)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from roughgas_service import boltzmann
from roughgas_service.models import SweepRequest
from roughgas_service.params import KERNEL_PARAMS


def _point(**kw):
    return dict(SweepRequest().points()[0], **kw)


def test_the_reference_shares_the_collision_rule_and_nothing_else():
    assert set(boltzmann.UNMATCHED) <= set(KERNEL_PARAMS)
    assert sorted(boltzmann.MATCHED) == ["beta0", "beta_min", "cohesion", "eps", "mu", "q",
                                         "t_c", "tc_mode"]
    edmd = _point(eps=0.9, mu=0.2)
    key = boltzmann.match_key(edmd)
    # N, phi, the equilibration and the method do not change the Boltzmann-Enskog T(tau)
    assert boltzmann.match_key(dict(edmd, method="dsmc", n_particles=10**6,
                                    volume_fraction=0.3, equilibration=0.0)) == key
    for name, value in (("eps", 0.8), ("mu", math.inf), ("beta0", 0.1), ("q", 0.5),
                        ("cohesion", 1e-3), ("t_c", 0.0), ("tc_mode", "rough"),
                        ("beta_min", -0.5)):
        assert boltzmann.match_key(dict(edmd, **{name: value})) != key, name
    assert boltzmann.match_key(dict(edmd, eps=1)) == boltzmann.match_key(dict(edmd, eps=1.0))


def test_reference_is_the_mean_of_the_replicas_on_the_jobs_grid():
    tau = np.array([0.0, 1.0, 10.0, 100.0])
    runs = [{"tau": tau, "T": np.array([1.0, 0.5, 0.1, 0.01]), "R": np.array([0, .1, .02, .002])},
            {"tau": tau, "T": np.array([1.0, 0.7, 0.3, 0.03]), "R": np.array([0, .1, .04, .004])}]
    ref = boltzmann.reference(tau, runs)
    np.testing.assert_allclose(ref["T"], [1.0, 0.6, 0.2, 0.02])
    np.testing.assert_allclose(ref["T_se"], [0.0, 0.1, 0.1, 0.01])  # std(ddof=1)/sqrt(2)
    assert ref["replicas"] == 2 and boltzmann.reference(tau, []) is None
    # another grid: a power law is interpolated exactly in log-log; outside it, NaN
    fine = np.logspace(0, 2, 9)
    one = boltzmann.reference(np.array([0.0, 3.0, 30.0, 300.0]),
                              [{"tau": np.concatenate([[0.0], fine]),
                                "T": np.concatenate([[1.0], fine ** -2.0]),
                                "R": np.concatenate([[0.0], 0.1 * fine ** -1.0])}])
    np.testing.assert_allclose(one["T"][:3], [1.0, 3.0 ** -2, 30.0 ** -2], rtol=1e-12)
    assert math.isnan(one["T"][3]) and np.isnan(one["T_se"]).all()


def test_split_factors_the_deviation_from_theory():
    """closure = dsmc/th - 1, spatial = sim/dsmc - 1 and total = sim/th - 1 at every sample,
    so (1 + closure)(1 + spatial) = 1 + total; samples before tau_from are ignored."""
    tau = np.array([0.0, 0.5, 1.0, 10.0, 100.0])
    th = {"T": 1.0 / (1 + tau) ** 2, "R": 0.1 / (1 + tau) ** 2}
    dsmc = {"tau": tau, "replicas": 3, "T": th["T"] * 1.02, "R": th["R"] * 0.95,
            "T_se": th["T"] * 0.001, "R_se": th["R"] * 0.004}
    sim = {"tau": tau, "T": dsmc["T"] * np.array([9, 9, 1.05, 1.04, 1.03]),
           "R": dsmc["R"] * 0.9}
    out = boltzmann.split(sim, dsmc, {"consistent": th, "paper": {"error": "no theory"}}, 1.0)
    T = out["theory"]["consistent"]["T"]
    assert T["closure"]["final"] == pytest.approx(0.02)
    assert T["spatial"]["final"] == pytest.approx(0.03)
    assert T["spatial"]["max_abs"] == pytest.approx(0.05)  # tau = 0 and 0.5 are left out
    assert 1 + T["total"]["final"] == pytest.approx(1.02 * 1.03)
    R = out["theory"]["consistent"]["R"]
    assert R["closure"]["final"] == pytest.approx(-0.05)
    assert R["spatial"]["final"] == pytest.approx(-0.1)
    assert out["theory"]["paper"] == {"error": "no theory"}
    assert out["spatial"]["T"]["final"] == pytest.approx(0.03)
    assert out["spatial"]["R"]["reference_se_final"] == pytest.approx(0.004 / 0.95)
    assert out["replicas"] == 3


def test_preferred_runs_reach_the_end_and_have_the_largest_n():
    """A reference combines the matching runs that reach the EDMD run's last time (when any
    do) and, of these, those of the largest N: one ensemble, the least noisy."""
    def run(n, end):
        return {"n_particles": n}, {"tau": np.array([0.0, 1.0, end])}
    runs = [run(1000, 100.0), run(10**5, 10.0), run(3250, 100.0), run(3250, 100.0)]
    assert boltzmann.preferred(runs, 100.0) == [2, 3]
    assert boltzmann.preferred(runs, 1e3) == [1]  # none reaches 1e3: the largest N of all
    assert boltzmann.preferred([], 100.0) == []
