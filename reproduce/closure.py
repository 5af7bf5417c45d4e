"""How much of each deviation from theory is the Gaussian closure and how much is spatial.

Beside every event-driven (EDMD) point of the reproduction a DSMC sweep solves the homogeneous
Boltzmann-Enskog equation with the same collision rule (``figures.dsmc_companion``,
docs/DSMC.md).  ``roughgas_service.boltzmann.split`` factors the deviation of the simulation
from a theory, T_sim/T_th = (1 + closure)(1 + spatial): closure = DSMC vs theory, spatial =
EDMD vs DSMC.  This module evaluates that split at the late times the verdicts use, with the
standard errors of the replica means (``split_at``, ``split_table``), does the same for the
late R/T of figure 6 and the phases of figure 4 (from the points ``evidence`` walks; the
standard error of a ratio is ``ratio_se``'s), and counts figure 9's fast spinners in both
methods.  Pure functions of the stored results; it writes nothing.
"""
from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any, Iterable, Mapping

import numpy as np

from roughgas_service import boltzmann

from .data import Point, gauss_half, gauss_share, mean_std
from .figures import EARLY_TAU, THEORIES, mu_text
from .tables import NO_SE, Table, ms, pct

QUANTITIES = boltzmann.QUANTITIES
PARTS = ("total", "closure", "spatial")
#: the column heads of the parts
PART_TEXT = {"total": "EDMD vs theory", "closure": "closure: DSMC vs theory",
             "spatial": "spatial: EDMD vs DSMC"}


def split_at(p: Point, tau: float) -> dict[str, Any] | None:
    """The split of ``p``'s deviation from each theory at its sample ``tau``: {"tau",
    "replicas", "dsmc_replicas", "dsmc_n", "theory": {theory: {quantity: {part: (value, se)}}}}
    with part in PARTS, values relative (0.05 = 5 %), se the standard error from the EDMD and
    DSMC replica means (the theory has none); None without DSMC runs or without a sample at
    tau.  The values are ``boltzmann.split``'s at that one sample."""
    ref = p.boltzmann
    hit = np.flatnonzero(np.isclose(p.tau, tau, rtol=1e-9, atol=0.0))
    if ref is None or not hit.size:
        return None
    i = int(hit[0])
    cut = slice(0, i + 1)
    sim = boltzmann.reference(p.tau, [r.curves for r in p.runs])  # the replicas' mean and SE
    curve = {"tau": p.tau[cut], **{q: sim[q][cut] for q in QUANTITIES}}
    ref_cut = dict(ref, **{k: np.asarray(v)[cut] for k, v in ref.items() if k != "replicas"})
    theory = {t: c if "error" in c else {q: np.asarray(c[q])[cut] for q in QUANTITIES}
              for t, c in p.theory.items()}
    parts = boltzmann.split(curve, ref_cut, theory, tau_from=float(p.tau[i]))
    out: dict[str, Any] = {"tau": float(p.tau[i]), "replicas": p.n,
                           "dsmc_replicas": int(ref["replicas"]),
                           "dsmc_n": int(p.dsmc.params["n_particles"]), "theory": {}}
    for t, by_q in parts["theory"].items():
        if "error" in by_q:
            continue
        out["theory"][t] = {}
        for q in QUANTITIES:
            e, e_se = sim[q][i], sim[f"{q}_se"][i]
            d, d_se = ref[q][i], ref[f"{q}_se"][i]
            th_q = theory[t][q][i]
            with np.errstate(divide="ignore", invalid="ignore"):
                se = {"total": e_se / th_q, "closure": d_se / th_q,
                      "spatial": ratio_se(e, e_se, d, d_se)}
            out["theory"][t][q] = {
                k: (math.nan if by_q[q][k]["final"] is None else by_q[q][k]["final"],
                    float(se[k]) if np.isfinite(se[k]) else math.nan) for k in PARTS}
    return out


def _pct_pair(v: tuple[float, float]) -> Any:
    return (pct(v[0]), pct(v[1])) if math.isfinite(v[0]) else "n/a (zero)"


def split_table(name: str, rows: list[tuple[str, Point, float, dict[str, Any] | None]]
                ) -> Table:
    """One row per point, time, theory and quantity: the deviation and its two parts, from
    each row's ``split_at(p, tau)``."""
    cols = ["point", "τ", "theory", "quantity", *PART_TEXT.values(), "replicas EDMD / DSMC (N)"]
    tab = Table(name, cols, {"τ": "{:g}", **{c: "{:+.1f}%" for c in PART_TEXT.values()}})
    for text, p, tau, s in rows:
        if s is None:
            why = "no DSMC run" if p.dsmc is None else f"no sample at τ = {tau:g}"
            tab.add(text, tau, "both", "T, R", *([f"n/a ({why})"] * 3), f"{p.n} / 0")
            continue
        for t in THEORIES:
            if t not in s["theory"]:
                continue
            for q in QUANTITIES:
                tab.add(text, s["tau"], t, q, *[_pct_pair(s["theory"][t][q][k]) for k in PARTS],
                        f"{s['replicas']} / {s['dsmc_replicas']} ({s['dsmc_n']})")
    return tab


def split_text(s: dict[str, Any] | None, quantities=QUANTITIES) -> str:
    """The split as a clause of a verdict: per quantity the spatial part and, per theory, the
    deviation and its closure part (mean ± SE, per cent; from ±100 % on as the factor 1 + x,
    "×7.2e+03 ± 6.4e+02"; a missing SE, e.g. of one DSMC replica, "± n/a", never "± 0")."""
    if s is None:
        return "no DSMC reference stored"

    def f(v: tuple[float, float]) -> str:
        if not math.isfinite(v[0]):
            return "n/a"
        known = math.isfinite(v[1])
        if abs(v[0]) >= 1.0:  # a factor reads better than thousands of per cent
            return f"×{1 + v[0]:.3g} ± {f'{v[1]:.2g}' if known else NO_SE}"
        if not known:
            return f"{pct(v[0]):+.1f} % ± {NO_SE}"
        return f"{pct(v[0]):+.1f} ± {pct(v[1]):.1f} %"

    out = []
    for q in quantities:
        ths = [t for t in THEORIES if t in s["theory"]]
        if not ths:
            continue
        sp = s["theory"][ths[0]][q]["spatial"]
        per = "; ".join(f"{t} {f(s['theory'][t][q]['total'])} = closure "
                        f"{f(s['theory'][t][q]['closure'])}" for t in ths)
        out.append(f"{q}: {per}, spatial {f(sp)}")
    return (f"at τ = {s['tau']:g} (EDMD {s['replicas']} replicas, DSMC {s['dsmc_replicas']} "
            f"at N = {s['dsmc_n']}) " + " | ".join(out))


def dominant(s: dict[str, Any] | None, q: str = "T", theory: str = "consistent") -> str:
    """Which part is larger in magnitude, "closure" or "spatial", or "neither" when both are
    within two standard errors of zero.  Where a part's standard error is missing (NaN: a side
    with one replica) nothing is tested against the noise, neither significance nor "neither":
    the larger part by magnitude, said to be untested ("spatial, by magnitude only: no standard
    error of the closure part").  "n/a" without the split or with a part undefined."""
    if s is None or theory not in s["theory"]:
        return "n/a"
    parts = {k: s["theory"][theory][q][k] for k in ("closure", "spatial")}
    if not all(math.isfinite(v) for v, _ in parts.values()):
        return "n/a"
    larger = max(parts, key=lambda k: abs(parts[k][0]))  # closure on a tie
    missing = [k for k, (_, e) in parts.items() if not math.isfinite(e)]
    if missing:
        return (f"{larger}, by magnitude only: no standard error of the "
                f"{' and the '.join(missing)} part{'s' if len(missing) > 1 else ''}")
    if not any(abs(v) > 2 * e for v, e in parts.values()):
        return "neither"
    return larger


# ============================================================================ figures 4 and 6
def ratio_se(a: float, se_a: float, b: float, se_b: float) -> float:
    """The standard error of the ratio r = a / b of two independent estimates, to first order:

        SE_r ≈ |r| sqrt((SE_a / a)^2 + (SE_b / b)^2).

    A missing standard error (NaN: a mean of one replica has none) gives a missing SE_r, never
    a smaller one: it is not taken as zero.  An exact b (a theory's value) has SE_b = 0, and
    then SE_r = SE_a / |b|.  NaN where r is undefined (a or b zero)."""
    a, b = np.float64(a), np.float64(b)
    with np.errstate(divide="ignore", invalid="ignore"):
        return float(abs(a / b) * math.hypot(se_a / a, se_b / b))


def _ratio_ms(r: np.ndarray) -> tuple[float, float]:
    """Mean and standard error of the positive per-replica ratios (NaN-free; the error NaN,
    missing, with one)."""
    m, sd, k = mean_std(r[r > 0])
    return m, sd / math.sqrt(k) if k > 1 else math.nan


def ratio_split(p: Point, asymptote: float | None) -> dict[str, Any] | None:
    """Figure 6's late R/T (over the last decade) and R/T at EARLY_TAU of EDMD and DSMC, and
    the split of the late one against the consistent ``asymptote``: closure = DSMC/asymptote
    - 1, spatial = EDMD/DSMC - 1, each (value, se) with se from ``ratio_se`` (NaN where a
    side has one replica)."""
    d = p.dsmc
    if d is None:
        return None
    e, dd = _ratio_ms(p.late_ratio()), _ratio_ms(d.late_ratio())
    ee, de = _ratio_ms(p.ratio_at(EARLY_TAU)), _ratio_ms(d.ratio_at(EARLY_TAU))

    def rel(a, b):
        if not (math.isfinite(a[0]) and math.isfinite(b[0]) and b[0] > 0):
            return (math.nan, math.nan)
        return (a[0] / b[0] - 1.0, ratio_se(a[0], a[1], b[0], b[1]))

    asym = (asymptote, 0.0) if asymptote else (math.nan, math.nan)
    return {"edmd": e, "dsmc": dd, "closure": rel(dd, asym), "spatial": rel(e, dd),
            "early_spatial": rel(ee, de), "edmd_phase": p.majority(),
            "dsmc_phase": d.majority()}


def fig6(rows: Iterable[tuple[Point, float | None, dict[str, Any] | None]]) -> SimpleNamespace:
    """The late R/T split of figure 6 from the walk over its points (``evidence.fig6``): per
    point, in the walk's order, (point, its consistent asymptote, ``ratio_split`` of it), a
    row where DSMC was run; and the medians over the points where both methods keep a
    constant ratio and the consistent theory has an asymptote."""
    tab = Table("fig6.split", ["μ", "ε", "EDMD late R/T", "DSMC late R/T",
                               "consistent asymptote", "closure: DSMC vs asymptote",
                               "spatial: EDMD vs DSMC", f"spatial at τ = {EARLY_TAU:g}",
                               "phase EDMD / DSMC"],
                {"EDMD late R/T": "{:.3g}", "DSMC late R/T": "{:.3g}",
                 "consistent asymptote": "{:.3g}", "closure: DSMC vs asymptote": "{:+.0f}%",
                 "spatial: EDMD vs DSMC": "{:+.0f}%", f"spatial at τ = {EARLY_TAU:g}": "{:+.1f}%"})
    both: list[dict[str, Any]] = []
    for p, a, s in rows:
        if s is None:
            continue
        if (s["edmd_phase"] == s["dsmc_phase"] == "constant_ratio" and a
                and math.isfinite(s["closure"][0]) and math.isfinite(s["spatial"][0])):
            both.append(s)
        tab.add(mu_text(p.mu), f"{p.eps:g}", s["edmd"], s["dsmc"],
                a if a else "none (rotation survives)", _pct_pair(s["closure"]),
                _pct_pair(s["spatial"]), _pct_pair(s["early_spatial"]),
                f"{s['edmd_phase'].replace('_', ' ')} / {s['dsmc_phase'].replace('_', ' ')}")
    med = {k: float(np.median([abs(s[k][0]) for s in both])) if both else math.nan
           for k in ("closure", "spatial", "early_spatial")}
    n_spatial = sum(abs(s["spatial"][0]) > abs(s["closure"][0]) for s in both)
    return SimpleNamespace(tab=tab, both=len(both), med=med, n_spatial=n_spatial)


def fig4(phases: Iterable[tuple[Mapping[str, str], str, str]]) -> SimpleNamespace:
    """The phases of figure 4 split, from the walk over its points (``evidence.fig4``): per
    point with a DSMC run, (each theory's R(0) = 0 prediction, EDMD's measured phase, DSMC's).
    Of the points where EDMD's phase differs from a theory's, those where DSMC shows the EDMD
    phase (the Boltzmann equation itself leaves the theory: closure) and those where DSMC
    shows the theory's (spatial)."""
    phases = list(phases)
    tab = Table("fig4.split", ["theory", "EDMD phase ≠ theory", "of these: DSMC = EDMD (closure)",
                               "DSMC = theory (spatial)", "DSMC undetermined or other",
                               "DSMC phase = theory (all determined DSMC points)"])
    out = {}
    for t in THEORIES:
        c = {"wrong": 0, "closure": 0, "spatial": 0, "other": 0, "dsmc_ok": 0, "dsmc_det": 0}
        for predicted, e, d in phases:
            pr = predicted[t]
            if d != "undetermined":
                c["dsmc_det"] += 1
                c["dsmc_ok"] += int(d == pr)
            if e == "undetermined" or e == pr:
                continue
            c["wrong"] += 1
            c["closure" if d == e else "spatial" if d == pr else "other"] += 1
        tab.add(t, c["wrong"], c["closure"], c["spatial"], c["other"],
                f"{c['dsmc_ok']}/{c['dsmc_det']}")
        out[t] = c
    return SimpleNamespace(tab=tab, counts=out)


# ============================================================================ figure 9
def spinner_table(points: list[tuple[str, Point]], taus, k_ref: int) -> SimpleNamespace:
    """The fast spinners of figure 9 at ``taus`` for each (method text, point): the share of
    R of the 5 fastest, of the fastest fraction 5/N_ref (the EDMD run's 5 fastest), of the
    fastest 1 % (mean ± std over replicas), and how many particles hold half of R (median and
    range over replicas: a replica without a fast spinner skews a mean; and the median's
    fraction of N), against a Gaussian (Maxwell) ω."""
    f_ref = 5.0 / k_ref
    fracs = (f_ref, 0.01)
    cols = ["method", "N", "τ", "replicas", "share of R: 5 fastest",
            f"share of R: fastest {pct(f_ref):.3g} % (= 5 of {k_ref})", "share of R: fastest 1 %",
            "particles holding half of R: median (range)", "their fraction of N (%, median)",
            "Gaussian ω: fraction holding half (%)"]
    fmt = {"N": "{:d}", "τ": "{:g}", "replicas": "{:d}",
           "their fraction of N (%, median)": "{:.3g}",
           "Gaussian ω: fraction holding half (%)": "{:.3g}"}
    tab = Table("fig9.spinners", cols, {**fmt, **{c: "{:.3f}" for c in cols[4:7]}})
    rows: dict[tuple[str, float], dict[str, Any]] = {}
    gh = pct(gauss_half(1_000_000) / 1_000_000)
    for text, p in points:
        n = int(p.params["n_particles"])
        counts = p.spinners(taus, 5, fracs)
        for t, cs in counts.items():  # in tau order
            if not cs:
                tab.add(text, n, t, 0, *(["n/a (no snapshot)"] * 5), gh)
                continue
            half = np.array([c["half"] for c in cs], dtype=float)
            r = {"n": n, "top5": ms([c["top"] for c in cs]),
                 "ref": ms([c["frac"][f_ref] for c in cs]),
                 "one": ms([c["frac"][0.01] for c in cs]), "half": float(np.median(half)),
                 "half_range": (float(half.min()), float(half.max())),
                 "half_frac": float(np.median(half)) / n * 100.0}
            rows[(text, t)] = r
            tab.add(text, n, t, len(cs), r["top5"], r["ref"], r["one"],
                    f"{r['half']:.4g} ({half.min():.0f} to {half.max():.0f})", r["half_frac"], gh)
    return SimpleNamespace(tab=tab, rows=rows, f_ref=f_ref, gauss_ref=gauss_share(f_ref),
                           gauss_half_pct=gh)
