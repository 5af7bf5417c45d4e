"""roughgas.analysis: replicas combined on their common tau grid (mean, standard error, range of
T, R and R/T; the relative deviation from a theory with its band).  Synthetic arrays whose mean
and standard error are known exactly, then one sweep of a real server combined the same way
as its jobs' own arrays."""
from __future__ import annotations

import math

import numpy as np
import pytest

from roughgas.analysis import Point, combine, ratio, relative_deviation

TAU = np.array([0.0, 0.5, 1.0, 2.0])
#: three replicas; at every tau the values are m - d, m, m + d: mean m, sample sd d,
#: standard error d / sqrt(3)
M = np.array([1.0, 0.8, 0.5, 0.2])
D = np.array([0.0, 0.1, 0.05, 0.02])
T3 = np.vstack([M - D, M, M + D])
R3 = np.vstack([np.zeros(4), np.full(4, 0.1), np.full(4, 0.4)])


def test_combine_mean_se_and_range_are_exact():
    b = combine(T3)
    np.testing.assert_allclose(b.mean, M, rtol=1e-14)
    np.testing.assert_allclose(b.se, D / math.sqrt(3), rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(b.lo, M - D)
    np.testing.assert_array_equal(b.hi, M + D)
    np.testing.assert_array_equal(b.n, [3, 3, 3, 3])
    lo, hi = b.interval("se")
    np.testing.assert_allclose(hi - lo, 2 * D / math.sqrt(3), atol=1e-15)
    lo2, hi2 = b.interval("2se")
    np.testing.assert_allclose(hi2 - lo2, 4 * D / math.sqrt(3), atol=1e-15)
    assert b.interval("range") == (b.lo, b.hi)
    with pytest.raises(ValueError, match="band must be"):
        b.interval("sd")


def test_combine_leaves_out_non_finite_values_and_one_replica_has_no_se():
    a = np.array([[1.0, np.nan, 2.0], [3.0, 5.0, np.inf]])
    b = combine(a)
    np.testing.assert_array_equal(b.n, [2, 1, 1])
    np.testing.assert_allclose(b.mean, [2.0, 5.0, 2.0])
    assert b.se[0] == pytest.approx(math.sqrt(2.0) / math.sqrt(2.0))  # sd sqrt(2), n 2
    assert math.isnan(b.se[1]) and math.isnan(b.se[2])
    lo, hi = b.interval("se")  # no standard error: the band is the mean itself
    assert lo[1] == hi[1] == 5.0
    empty = combine(np.full((2, 2), np.nan))
    assert np.all(np.isnan(empty.mean)) and np.all(empty.n == 0)
    with pytest.raises(ValueError, match="shape"):
        combine(np.ones(3))


def test_ratio_and_relative_deviation():
    np.testing.assert_array_equal(ratio([1.0, 2.0, 3.0], [2.0, 0.0, -1.0]),
                                  [0.5, np.nan, np.nan])
    d = relative_deviation(np.array([[2.0, 1.0, 1.0]]), np.array([1.0, 0.0, np.inf]))
    np.testing.assert_array_equal(d, [[1.0, np.nan, np.nan]])


def _point() -> Point:
    theory = {"consistent": {"T": M * 1.25, "R": np.full(4, 0.2)},
              "paper": {"T": M, "R": np.full(4, 0.25)}}
    return Point.from_replicas({"eps": 0.9, "mu": math.inf, "beta0": 0.5}, [TAU] * 3,
                               list(T3), list(R3), theory, job_ids=[7, 8, 9], seeds=[1, 2, 3])


def test_point_bands_of_T_R_and_R_over_T():
    p = _point()
    assert p.n_replicas == 3 and p.job_ids == (7, 8, 9) and p.seeds == (1, 2, 3)
    np.testing.assert_allclose(p.band("T").mean, M)
    r = p.band("R")
    np.testing.assert_allclose(r.mean, np.full(4, 0.5 / 3))
    np.testing.assert_allclose(r.se, np.full(4, np.std([0, 0.1, 0.4], ddof=1) / math.sqrt(3)))
    # R/T is combined per replica: the mean of the ratios, not the ratio of the means
    per_replica = R3 / T3
    np.testing.assert_allclose(p.band("R/T").mean, per_replica.mean(axis=0))
    assert not np.allclose(p.band("R/T").mean, r.mean / M)
    assert p.label() == "eps=0.9, mu=inf, beta0=0.5"
    with pytest.raises(ValueError, match="quantity"):
        p.band("W")


def test_point_deviation_from_either_theory():
    p = _point()
    dc = p.deviation("T")  # consistent by default: theory 1.25 M, so mean 1/1.25 - 1 = -0.2
    np.testing.assert_allclose(dc.mean, np.full(4, -0.2), atol=1e-14)
    np.testing.assert_allclose(dc.se, D / math.sqrt(3) / (1.25 * M), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(dc.lo, (M - D) / (1.25 * M) - 1.0, atol=1e-14)
    dp = p.deviation("T", theory="paper")
    np.testing.assert_allclose(dp.mean, np.zeros(4), atol=1e-14)
    dr = p.deviation("R/T", "paper")  # paper R/T = 0.25 / M
    np.testing.assert_allclose(dr.mean, (R3 / T3).mean(axis=0) / (0.25 / M) - 1.0)
    with pytest.raises(ValueError, match="theory must be"):
        p.deviation("T", theory="neither")


def test_missing_theory_and_mismatched_grids():
    p = Point.from_replicas({"eps": 0.9}, [TAU], [M], [M], {},
                            theory_errors={"paper": "no floor"}, job_ids=[4])
    assert not p.has_theory("paper")
    with pytest.raises(LookupError, match="no floor"):
        p.theory("T", "paper")
    with pytest.raises(LookupError, match="not computed"):
        p.deviation("T")
    with pytest.raises(ValueError, match="job 6 has another tau grid"):
        Point.from_replicas({}, [TAU, TAU * 2], [M, M], [M, M], job_ids=[5, 6])
    with pytest.raises(ValueError, match="at least one replica"):
        Point.from_replicas({}, [], [], [])


def test_points_of_a_real_sweep(sweep34):
    """3 points x 4 replicas through the server: every point's band is the mean and standard
    error of its jobs' own arrays, and its deviation is against the job's consistent theory."""
    sweep = sweep34
    points = sweep.points()
    assert [p.params["eps"] for p in points] == [0.9, 0.8, 0.7]
    results = {r.id: r for r in sweep.results()}
    for p in points:
        assert p.n_replicas == 4 and len(set(p.seeds)) == 4
        Ts = np.vstack([results[j].T for j in p.job_ids])
        assert all(results[j].params["eps"] == p.params["eps"] for j in p.job_ids)
        np.testing.assert_allclose(p.band("T").mean, Ts.mean(axis=0), rtol=1e-12)
        np.testing.assert_allclose(p.band("T").se[1:],
                                   Ts.std(axis=0, ddof=1)[1:] / 2.0, rtol=1e-9)
        consistent = results[p.job_ids[0]].theory().T  # the default theory
        np.testing.assert_allclose(p.theory("T"), consistent)
        late = p.tau >= 1.0
        np.testing.assert_allclose(p.deviation("T").mean[late],
                                   Ts.mean(axis=0)[late] / consistent[late] - 1, rtol=1e-9)
        assert p.has_theory("paper") and p.has_theory("consistent")
    # the same points are the replicas of the sweep's jobs, each job once
    assert sorted(j for p in points for j in p.job_ids) == sorted(results)
