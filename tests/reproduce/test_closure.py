"""reproduce.closure: the split of a deviation from theory into its closure part (DSMC vs theory)
and its spatial part (EDMD vs DSMC), T_sim/T_th = (1 + closure)(1 + spatial), with the standard
errors of the replica means, on constructed points whose answer is known; and the split of
figure 4's phase disagreements.

No ``__init__.py`` here on purpose (see test_reproduce.py)."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from reproduce import closure  # noqa: E402
from reproduce.data import Point, Run  # noqa: E402

TAU = np.array([0.0, 1.0, 10.0, 100.0])
PARAMS = {"eps": 0.9, "mu": 0.2, "beta0": 0.5, "beta_min": -1.0, "cohesion": 0.0,
          "n_particles": 1000}


def run(T, R, method="edmd", phase="constant_ratio", n=1000) -> Run:
    params = dict(PARAMS, n_particles=n, **({"method": "dsmc"} if method == "dsmc" else {}))
    return Run(job_id=0, seed=0, params=params, summary={"measured": phase},
               curves={"tau": TAU, "T": np.asarray(T, float), "R": np.asarray(R, float)},
               created_at=0.0, started_at=None, finished_at=None)


def point(edmd_T, dsmc_T, theory_T=(1.0, 1.0, 1.0, 1.0), edmd_phase="constant_ratio",
          dsmc_phase="constant_ratio") -> Point:
    """An EDMD point whose DSMC reference and theory are given (R = T / 2 throughout)."""
    p = Point(PARAMS, [run(T, np.asarray(T) / 2, phase=edmd_phase) for T in edmd_T])
    d_runs = [run(T, np.asarray(T) / 2, "dsmc", dsmc_phase, 10**5) for T in dsmc_T]
    d = Point(d_runs[0].params, d_runs)
    th = np.asarray(theory_T, float)
    p.__dict__["dsmc"] = d  # the cached properties a stored point computes from the store
    p.__dict__["theory"] = {"consistent": {"T": th, "R": th / 2},
                            "paper": {"error": "not applicable here"}}
    return p


def test_split_at_factors_the_deviation():
    # theory 1; DSMC 1.0 and 1.2 (mean 1.1, SE 0.1); EDMD 1.21 +- 0.11 (mean 1.21, SE 0.11)
    p = point(edmd_T=[[1, 1, 1, 1.10], [1, 1, 1, 1.32]], dsmc_T=[[1, 1, 1, 1.0], [1, 1, 1, 1.2]])
    s = closure.split_at(p, 100.0)
    assert s["tau"] == 100.0 and s["replicas"] == 2 and s["dsmc_replicas"] == 2
    assert s["dsmc_n"] == 10**5 and set(s["theory"]) == {"consistent"}
    for q in ("T", "R"):
        parts = s["theory"]["consistent"][q]
        assert parts["closure"][0] == pytest.approx(0.10)
        assert parts["spatial"][0] == pytest.approx(0.10)
        assert parts["total"][0] == pytest.approx(0.21)
        assert (1 + parts["closure"][0]) * (1 + parts["spatial"][0]) == pytest.approx(
            1 + parts["total"][0])
        assert parts["closure"][1] == pytest.approx(0.1)        # SE of the DSMC mean / theory
        assert parts["total"][1] == pytest.approx(0.11)         # SE of the EDMD mean / theory
        assert parts["spatial"][1] == pytest.approx(1.1 * math.hypot(0.11 / 1.21, 0.1 / 1.1))


def test_split_at_an_earlier_time_and_where_there_is_none():
    p = point(edmd_T=[[1, 1, 0.5, 1]] * 2, dsmc_T=[[1, 1, 0.4, 1]] * 2)
    s = closure.split_at(p, 10.0)  # the value at tau = 10, not at the last sample
    assert s["theory"]["consistent"]["T"]["spatial"][0] == pytest.approx(0.25)
    assert s["theory"]["consistent"]["T"]["closure"][0] == pytest.approx(-0.6)
    assert closure.split_at(p, 50.0) is None      # not a sample time
    alone = Point(PARAMS, p.runs)
    alone.__dict__["dsmc"] = None
    assert closure.split_at(alone, 10.0) is None  # no DSMC run stored
    tab = closure.split_table("t", [("x", alone, 10.0, closure.split_at(alone, 10.0))])
    assert "no DSMC run" in tab.rows[0][4]


def test_dominant_part():
    big_spatial = point(edmd_T=[[1, 1, 1, 1.5], [1, 1, 1, 1.52]],
                        dsmc_T=[[1, 1, 1, 1.01], [1, 1, 1, 1.0]])
    assert closure.dominant(closure.split_at(big_spatial, 100.0)) == "spatial"
    big_closure = point(edmd_T=[[1, 1, 1, 0.6], [1, 1, 1, 0.62]],
                        dsmc_T=[[1, 1, 1, 0.6], [1, 1, 1, 0.61]])
    assert closure.dominant(closure.split_at(big_closure, 100.0)) == "closure"
    noise = point(edmd_T=[[1, 1, 1, 0.9], [1, 1, 1, 1.1]], dsmc_T=[[1, 1, 1, 0.95],
                                                                    [1, 1, 1, 1.05]])
    assert closure.dominant(closure.split_at(noise, 100.0)) == "neither"


def test_ratio_se_propagates_a_missing_error():
    # SE_r = |r| sqrt((SE_a/a)^2 + (SE_b/b)^2)
    assert closure.ratio_se(1.0, 0.1, 2.0, 0.2) == pytest.approx(0.5 * math.hypot(0.1, 0.1))
    assert closure.ratio_se(-1.0, 0.1, 2.0, 0.0) == pytest.approx(0.05)  # exact b: SE_a / |b|
    assert math.isnan(closure.ratio_se(1.0, math.nan, 2.0, 0.2))  # missing, not zero
    assert math.isnan(closure.ratio_se(1.0, 0.1, 2.0, math.nan))
    assert math.isnan(closure.ratio_se(0.0, 0.1, 2.0, 0.2))       # r = 0: no relative error


def ratio_point(edmd: list[float], dsmc: list[float]) -> Point:
    """An EDMD point with T = 1 throughout and R/T constant per replica (``edmd``), its DSMC
    runs likewise (``dsmc``), the consistent theory T = 1, R = 1/2."""
    p = point(edmd_T=[[1, 1, 1, 1]] * len(edmd), dsmc_T=[[1, 1, 1, 1]] * len(dsmc))
    for r, k in zip(p.runs + p.dsmc.runs, edmd + dsmc):
        r.curves["R"] = r.curves["T"] * k
    return p


def test_both_splits_give_a_ratio_the_same_standard_error():
    """Figure 6's R/T split (ratio_split) and the split at a time (split_at) take the spatial
    part's SE from ratio_se: with one DSMC replica (no SE) neither has one, where a missing SE
    taken as zero would have made the figure 6 part look better known than it is."""
    # EDMD late R/T 0.5 and 0.6: 0.55 +- 0.05; DSMC 0.5 and 0.54: 0.52 +- 0.02
    two = closure.ratio_split(ratio_point([0.5, 0.6], [0.5, 0.54]), 0.5)
    assert two["spatial"][0] == pytest.approx(0.55 / 0.52 - 1)
    assert two["spatial"][1] == pytest.approx(closure.ratio_se(0.55, 0.05, 0.52, 0.02))
    assert two["closure"][1] == pytest.approx(0.02 / 0.5)  # against an exact asymptote
    one = closure.ratio_split(ratio_point([0.5, 0.6], [0.5]), 0.5)
    assert one["spatial"][0] == pytest.approx(0.1)
    assert math.isnan(one["spatial"][1]) and math.isnan(one["closure"][1])
    for dsmc, has_se in (([0.5, 0.54], True), ([0.5], False)):
        s = closure.split_at(ratio_point([0.5, 0.6], dsmc), 100.0)
        se = s["theory"]["consistent"]["R"]["spatial"][1]
        if has_se:
            assert se == pytest.approx(closure.ratio_se(0.55, 0.05, 0.52, 0.02))
        else:
            assert math.isnan(se)


def test_fig4_split_counts_the_side_dsmc_takes():
    pred = {"consistent": "constant_ratio", "paper": "surviving_rotation"}
    # per point: the predictions, EDMD's phase and DSMC's, as evidence.fig4's walk gives them
    phases = [(pred, e, d)
              for e, d in (("surviving_rotation", "surviving_rotation"),   # closure vs consistent
                           ("surviving_rotation", "constant_ratio"),       # spatial vs consistent
                           ("constant_ratio", "constant_ratio"),           # agrees with consistent
                           ("surviving_rotation", "undetermined"))]
    out = closure.fig4(phases)
    c = out.counts["consistent"]
    assert (c["wrong"], c["closure"], c["spatial"], c["other"]) == (3, 1, 1, 1)
    assert (c["dsmc_ok"], c["dsmc_det"]) == (2, 3)
    p = out.counts["paper"]  # the paper theory predicts survival: only the third point differs
    assert (p["wrong"], p["closure"], p["spatial"]) == (1, 1, 0)
    assert len(out.tab.rows) == 2


def test_a_missing_standard_error_reads_as_missing():
    """One DSMC replica has no standard error: the closure and spatial parts' SEs are missing
    (NaN), and every place that shows them says so: the split table's Markdown "± n/a" and
    its JSON null (not 0.0), the verdict clause "± n/a" (not "± 0.0"); the total, from two
    EDMD replicas, keeps its SE."""
    import json
    p = point(edmd_T=[[1, 1, 1, 1.5], [1, 1, 1, 1.52]], dsmc_T=[[1, 1, 1, 1.01]])
    s = closure.split_at(p, 100.0)
    parts = s["theory"]["consistent"]["T"]
    assert math.isnan(parts["closure"][1]) and math.isnan(parts["spatial"][1])
    assert parts["total"][1] == pytest.approx(0.01)  # SE of (1.5, 1.52) / theory 1
    tab = closure.split_table("t", [("x", p, 100.0, s)])
    cols = [tab.columns.index(closure.PART_TEXT[k]) for k in closure.PARTS]
    rows = json.loads(json.dumps(tab.json()))["rows"]
    for row in rows:
        total, clo, spa = (row[c] for c in cols)
        assert clo[1] is None and spa[1] is None, row
        assert isinstance(total[1], float) and total[1] > 0, row
    md = tab.markdown()
    assert md.count("± n/a") == 2 * len(rows) and "± 0" not in md
    text = closure.split_text(s)
    assert "closure +1.0 % ± n/a" in text and "spatial +49.5 % ± n/a" in text
    assert "± 0" not in text
    assert "+51.0 ± 1.0 %" in text  # a known SE as before


def test_dominant_claims_nothing_from_a_missing_standard_error():
    """dominant tests a part against two standard errors; with one missing it tests nothing:
    neither "neither" nor a bare part name (which the verdict reads as significant), but the
    larger part by magnitude, said to be untested, naming the part without an SE."""
    # spatial +49.5 %, closure +1 %: with two DSMC replicas both SEs exist and spatial wins
    two = point(edmd_T=[[1, 1, 1, 1.5], [1, 1, 1, 1.52]], dsmc_T=[[1, 1, 1, 1.0], [1, 1, 1, 1.02]])
    assert closure.dominant(closure.split_at(two, 100.0)) == "spatial"
    one = point(edmd_T=[[1, 1, 1, 1.5], [1, 1, 1, 1.52]], dsmc_T=[[1, 1, 1, 1.01]])
    assert closure.dominant(closure.split_at(one, 100.0)) == (
        "spatial, by magnitude only: no standard error of the closure and the spatial parts")
    # noise: EDMD 0.9 and 1.1 (1.0 +- 0.1) against one DSMC replica 0.95, closure -5 % and
    # spatial +5.3 %; an SE taken as 0 made both look significant ("spatial"); untested now,
    # and not "neither" either
    noise = point(edmd_T=[[1, 1, 1, 0.9], [1, 1, 1, 1.1]], dsmc_T=[[1, 1, 1, 0.95]])
    got = closure.dominant(closure.split_at(noise, 100.0))
    assert got.startswith("spatial, by magnitude only") and "neither" not in got
    # one part missing its SE: named alone
    s = closure.split_at(two, 100.0)
    s["theory"]["consistent"]["T"]["closure"] = (0.01, math.nan)
    assert closure.dominant(s) == ("spatial, by magnitude only: no standard error of the "
                                   "closure part")
