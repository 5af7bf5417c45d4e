"""The numbers of the reproduction report, computed from the stored results and the theory.

Every function here reads the stored simulation results (``reproduce.data`` through a
``Results``) and evaluates ``roughgas_service.theory`` on the stored tau grids; it returns the
report's tables and the numbers its prose and verdicts quote, and writes nothing.  One function
per section of the report (``fig1`` ... ``fig10``, ``theories``, ``sizes``, ``run_stats``).
"""
from __future__ import annotations

import datetime as _dt
import math
from types import SimpleNamespace
from typing import Any, Callable

import numpy as np
from scipy import special

from roughgas_service import theory as th

from . import closure, figures
from .data import Point, Store, SweepData, gauss_half, gauss_share, spinner_counts
from .figures import THEORIES, Mode, label, mu_text
from .tables import Table, ms, ms_pct, pct

DEV_TAUS = (1.0, 10.0, 100.0, 1000.0)
#: the theory comparison uses the decades up to here (later, large boxes of strongly inelastic
#: gases leave the homogeneous state: the finite-size check)
EVIDENCE_TAU_MAX = 1e4
PHASE_LETTER = {"constant_ratio": "R", "surviving_rotation": "S", "undetermined": "?"}
PAPER_NUMBERS = {"mu1(0.9, 0.5)": 0.08507, "mu2(0.9)": 0.16222, "mu1(0.97, -0.99)": 0.08717}
# Gaussian (Maxwell) reference for figure 9: std of ln|w| = sqrt(psi'(3/2))/2
GAUSS_STD_LNW = math.sqrt(float(special.polygamma(1, 1.5))) / 2.0


class Numbers(SimpleNamespace):
    """The tables and numbers of one section of the report, by name."""


class Results:
    """The stored results of one mode (full or quick), looked up by the figures' sweep keys."""

    def __init__(self, store: Store, mode: Mode):
        self.store, self.mode = store, mode

    def sweep(self, key: str) -> SweepData:
        sd = self.store.sweep(label(self.mode, key))
        if sd is None or not sd.points:
            raise LookupError(f"no stored results for sweep {label(self.mode, key)} in the "
                              "database: run `python -m reproduce.run` first")
        return sd

    def grid(self) -> list[Point]:
        return figures.grid_points(self.store, self.mode)

    def size_point(self, n: int, eps: float, mu: float) -> Point | None:
        """The point (eps, mu) of the finite-size check at N = n, if it was run."""
        sd = self.store.sweep(label(self.mode, f"size{n}"))
        if sd is None:
            return None
        try:
            return sd.point(eps=eps, mu=mu)
        except KeyError:
            return None


# ============================================================================ statistics
def deviation_table(name: str, points: list[tuple[str, Point]]) -> Table:
    cols = ["point", "theory"] + [f"T @ τ={t:g}" for t in DEV_TAUS] + [f"R @ τ={t:g}"
                                                                       for t in DEV_TAUS]
    tab = Table(name, cols, {c: "{:+.1f}%" for c in cols[2:]})
    for text, p in points:
        for t in THEORIES:
            reason = p.theory.get(t, {}).get("error")
            if reason:
                tab.add(text, t, *(["n/a: " + reason.split(";")[0]] + ["n/a"] * 7))
                continue
            cells = []
            for name_ in ("T", "R"):
                for tau in DEV_TAUS:
                    d = p.deviation(t, name_, tau)
                    if tau > p.tau.max():
                        cells.append(f"n/a (run ends at τ={p.tau.max():g})")
                    elif not np.isfinite(d).any():
                        cells.append("n/a (zero)")
                    else:
                        cells.append(ms_pct(d))
            tab.add(text, t, *cells)
    return tab


def decades(p: Point) -> list[float]:
    """tau = 1, 10, 100, ... up to the end of the run."""
    return [10.0 ** k for k in range(0, int(math.floor(math.log10(p.tau.max()) + 1e-9)) + 1)]


def mean_abs_dev(p: Point, theory: str, name: str, taus=DEV_TAUS) -> float:
    vals = []
    for tau in taus:
        if tau > p.tau.max():
            continue
        d = p.deviation(theory, name, tau)
        d = d[np.isfinite(d)]
        if d.size:
            vals.append(abs(float(d.mean())))
    return float(np.mean(vals)) if vals else math.nan


def max_abs_dev_mean_curve(p: Point, theory: str, name: str, tau_lo: float = 1.0,
                           tau_hi: float = math.inf) -> float:
    c = p.theory.get(theory, {})
    if "error" in c:
        return math.nan
    Y = p.stack(name)
    with np.errstate(divide="ignore", invalid="ignore"):
        m = np.exp(np.mean(np.log(Y), axis=0))
    sel = (p.tau >= tau_lo) & (p.tau <= tau_hi) & (c[name] > 0) & np.isfinite(m)
    if not sel.any():
        return math.nan
    return float(np.max(np.abs(m[sel] / c[name][sel] - 1.0)))


def max_dev_to_1e4(p: Point) -> dict[str, dict[str, float]]:
    """Largest |deviation| of the replica-mean T and R curves from each theory, 1 <= tau <= 1e4."""
    return {t: {n: max_abs_dev_mean_curve(p, t, n, 1.0, 1e4) for n in ("T", "R")}
            for t in THEORIES}


def geo_mean_R(p: Point) -> np.ndarray:
    """Replica geometric mean of R(tau), with R = 0 floored at 1e-300."""
    return np.exp(np.mean(np.log(np.maximum(p.stack("R"), 1e-300)), axis=0))


def measured_text(p: Point) -> str:
    m = p.measured()
    order = ("constant_ratio", "surviving_rotation", "undetermined")
    return ", ".join(f"{m[k]}/{p.n} {k.replace('_', ' ')}" for k in order if m.get(k))


def predicted(p: Point, theory: str) -> dict[str, Any]:
    a = th.asymptote(eps=p.eps, mu=p.mu, beta0=p.beta0, theory=theory, R0=0.0)
    return {"phase": a.phase, "reached": a.reached, "ratio": a.ratio}


def late_table(name: str, points: list[tuple[str, Point]]) -> Table:
    cols = ["point", "replicas", "a_T = dlnT/dlnτ", "a_R = dlnR/dlnτ", "late R/T",
            "measured", "paper: phase, R/T", "consistent: phase, R/T"]
    tab = Table(name, cols, {"a_T = dlnT/dlnτ": "{:.3f}", "a_R = dlnR/dlnτ": "{:.3f}",
                             "late R/T": "{:.4g}", "replicas": "{:d}"})
    for text, p in points:
        th_cells = []
        for t in THEORIES:
            if p.beta_min > -1:
                th_cells.append("n/a (the phase analysis has no roughness floor)")
                continue
            pr = predicted(p, t)
            th_cells.append(f"{pr['phase']}, " + (f"{pr['ratio']:.4g}" if pr["ratio"] is not None
                                                  else "R survives"))
        aT, aR = ms(p.exponents("T")), ms(p.exponents("R"))
        lr = p.late_ratio()
        tab.add(text, p.n, aT if math.isfinite(aT[0]) else "n/a (T not positive)",
                aR if math.isfinite(aR[0]) else "n/a (R = 0)",
                ms(lr) if np.isfinite(lr).any() else "n/a (R = 0)", measured_text(p), *th_cells)
    return tab


def window(p: Point) -> str:
    return f"τ ∈ [{p.tau.max() / 10:g}, {p.tau.max():g}]"


def split_taus(p: Point, taus: tuple[float, ...] = ()) -> list[float]:
    """The times of a figure's closure/spatial split: ``taus`` within the run, and its end."""
    return sorted({t for t in taus if t < p.tau.max()} | {float(p.tau.max())})


def one_point(res: Results, key: str, text: str, taus: tuple[float, ...] = ()) -> Numbers:
    """A figure of one simulated point: the point, its late-time and deviation tables, the
    closure/spatial split at ``split_taus(p, taus)`` (``split``: the last of them)."""
    p = res.sweep(key).points[0]
    late = split_taus(p, taus)
    splits = [closure.split_at(p, t) for t in late]
    return Numbers(p=p, lt=late_table(f"{key}.late", [(text, p)]),
                   dv=deviation_table(f"{key}.deviation", [(text, p)]),
                   sp=closure.split_table(f"{key}.split", [(text, p, t, s) for t, s
                                                           in zip(late, splits)]),
                   splits=splits)


def curves(res: Results, key: str, order: Callable[[Point], float],
           name: Callable[[Point], str]) -> Numbers:
    """A figure of several points: the points in ``order``, with their ``name``s, and their
    late-time and deviation tables."""
    pts = sorted(res.sweep(key).points, key=order)
    named = [(name(p), p) for p in pts]
    return Numbers(pts=pts, named=named, lt=late_table(f"{key}.late", named),
                   dv=deviation_table(f"{key}.deviation", named))


# ============================================================================ the sections
def run_stats(res: Results) -> Numbers:
    """The stored jobs of every sweep: how many, which kernel, when, how long the workers ran."""
    m = res.mode
    runs = []
    kernel = set()
    for key in figures.sweeps(m):
        sd = res.store.sweep(label(m, key), method=None)
        if sd is None:
            continue
        for p in sd.points:
            runs += p.runs
            kernel |= {r.kernel_version for r in p.runs}
    uniq = {r.job_id: r for r in runs}.values()
    t0 = min(r.created_at for r in uniq)
    spans = sorted((r.started_at, r.finished_at) for r in uniq
                   if r.started_at is not None and r.finished_at is not None)
    busy, cur = 0.0, None
    for a, b in spans:  # union of the jobs' run intervals: the time the workers were busy
        if cur is None or a > cur[1]:
            if cur is not None:
                busy += cur[1] - cur[0]
            cur = [a, b]
        else:
            cur[1] = max(cur[1], b)
    if cur is not None:
        busy += cur[1] - cur[0]
    cpu = sum(b - a for a, b in spans)
    when = _dt.datetime.fromtimestamp(t0, _dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    return Numbers(n_jobs=len(uniq), kernel=kernel, when=when, busy=busy, cpu=cpu)


def fig1() -> Table:
    tab = Table("fig1.gamma0", ["μ", "γ₀/π", "β(π/2)", "β(π)"], {"γ₀/π": "{:.4f}",
                                                                 "β(π/2)": "{:.3f}",
                                                                 "β(π)": "{:.3f}"})
    for mu in (0.0, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, math.inf):
        g0 = th.gamma0(eps=0.5, mu=mu, beta0=0.5)
        b = th.beta(np.array([math.pi / 2, math.pi]), eps=0.5, mu=mu, beta0=0.5)
        tab.add(mu_text(mu), g0 / math.pi, float(b[0]), float(b[1]))
    return tab


def fig2(res: Results) -> Numbers:
    n = one_point(res, "fig2", "soda-lime glass", (1e4,))
    n.mx = max_dev_to_1e4(n.p)
    return n


def small_box(res: Results, eps: float, mu: float) -> Numbers | None:
    """The point (eps, mu) in the smallest box of the finite-size check: a_T and Delta T at 1000."""
    if not res.mode.sizes:
        return None
    n = min(res.mode.sizes)
    p = res.size_point(n, eps, mu)
    if p is None:
        return None
    return Numbers(n=n, aT=ms(p.exponents("T")),
                   dT={t: ms_pct(p.deviation(t, "T", 1000.0))[0] for t in THEORIES})


def fig3(res: Results) -> Numbers:
    n = one_point(res, "fig3", "ε 0.3, μ 0.2, β₀ 0.5", (1e3,))
    p = n.p
    n.aT, n.sT = ms(p.exponents("T"))
    n.aR = ms(p.exponents("R"))[0]
    n.devR = {t: mean_abs_dev(p, t, "R") for t in THEORIES}
    n.devT = {t: mean_abs_dev(p, t, "T") for t in THEORIES}
    n.small = small_box(res, 0.3, 0.2)
    return n


def fig4(res: Results) -> Numbers:
    pts = [p for p in res.grid() if p.mu in res.mode.grid_mu]
    mus = sorted(set(p.mu for p in pts))
    epss = sorted(set(p.eps for p in pts))
    cols = ["ε \\ μ"] + [mu_text(x) for x in mus]
    grid_tab = Table("fig4.phases", cols)
    agree = {t: [0, 0] for t in THEORIES}
    wrong: dict[str, list[str]] = {t: [] for t in THEORIES}
    und = 0
    phases = []  # (predictions, EDMD phase, DSMC phase) of the points with DSMC: closure.fig4
    for e in epss:
        cells = []
        for mu in mus:
            p = next((q for q in pts if q.eps == e and q.mu == mu), None)
            if p is None:
                cells.append("not run")
                continue
            maj = p.majority()
            letters = "".join(PHASE_LETTER[r.summary.get("measured", "undetermined")]
                              for r in p.runs)
            pr = {t: predicted(p, t)["reached"] for t in THEORIES}
            dsmc = p.dsmc.majority() if p.dsmc is not None else None
            if dsmc is not None:
                phases.append((pr, maj, dsmc))
            cells.append(f"{letters} (p {PHASE_LETTER[pr['paper']]}, c "
                         f"{PHASE_LETTER[pr['consistent']]}, DSMC "
                         f"{PHASE_LETTER[dsmc] if dsmc is not None else '-'})")
            if maj == "undetermined":
                und += 1
                continue
            for t in THEORIES:
                agree[t][1] += 1
                agree[t][0] += int(pr[t] == maj)
                if pr[t] != maj:
                    wrong[t].append(f"({e:g}, {mu_text(mu)}: {PHASE_LETTER[maj]})")
        grid_tab.add(f"{e:g}", *cells)
    sm = Table("fig4.agreement", ["theory", "grid points with a measured phase",
                                  "agreeing with the theory's R(0)=0 prediction", "fraction"],
               {"grid points with a measured phase": "{:d}",
                "agreeing with the theory's R(0)=0 prediction": "{:d}", "fraction": "{:.2f}"})
    for t in THEORIES:
        n_ok, n = agree[t]
        sm.add(t, n, n_ok, n_ok / n if n else "n/a (no determined point)")
    return Numbers(pts=pts, grid_tab=grid_tab, sm=sm, agree=agree, wrong=wrong, und=und,
                   split=closure.fig4(phases))


def fig5() -> Numbers:
    tab = Table("fig5.critical", ["quantity", "printed in the paper", "paper theory",
                                  "consistent theory"],
                {"printed in the paper": "{:.5f}", "paper theory": "{:.5f}",
                 "consistent theory": "{:.5f}"})
    vals = {}
    for t in THEORIES:
        vals[t] = {"mu1(0.9, 0.5)": th.mu1(eps=0.9, beta0=0.5, theory=t),
                   "mu2(0.9)": th.mu2(eps=0.9, theory=t),
                   "mu1(0.97, -0.99)": th.mu1(eps=0.97, beta0=-0.99, theory=t)}
    names = {"mu1(0.9, 0.5)": "μ₁ (ε 0.9, β₀ 0.5)", "mu2(0.9)": "μ₂ (ε 0.9)",
             "mu1(0.97, -0.99)": "μ₁ (ε 0.97, β₀ −0.99), figure 7"}
    for k, printed in PAPER_NUMBERS.items():
        tab.add(names[k], printed, vals["paper"][k], vals["consistent"][k])
    ztab = Table("fig5.zeros", ["μ", "paper: zeros k = R/T of f", "consistent: zeros"])
    for mu in (0.05, 0.1, 0.12, 0.2, 0.3, math.inf):
        z = {t: th.zeros(eps=0.9, mu=mu, beta0=0.5, theory=t) for t in THEORIES}
        ztab.add(mu_text(mu), *[", ".join(f"{x:.4g}" for x in z[t]) or "none (smooth)"
                                for t in THEORIES])
    return Numbers(tab=tab, ztab=ztab, vals=vals)


def fig6(res: Results) -> Numbers:
    pts = [p for p in res.grid() if p.mu in res.mode.ratio_mu]
    early = figures.EARLY_TAU
    tab = Table("fig6.ratios", ["μ", "ε", f"sim R/T at τ={early:g}",
                                f"consistent R/T at τ={early:g}", "sim late R/T",
                                "measured (late)", "paper asymptote", "consistent asymptote"],
                {f"sim R/T at τ={early:g}": "{:.4g}", f"consistent R/T at τ={early:g}": "{:.4g}",
                 "sim late R/T": "{:.4g}", "paper asymptote": "{:.4g}",
                 "consistent asymptote": "{:.4g}"})
    close = {t: [0, 0] for t in THEORIES}
    late_close = {t: [0, 0] for t in THEORIES}
    splits = []  # (point, consistent asymptote, its ratio_split): closure.fig6
    for p in sorted(pts, key=lambda p: (p.mu, p.eps)):
        r = p.late_ratio()
        pr = {t: predicted(p, t) for t in THEORIES}
        asym = pr["consistent"]["ratio"]
        splits.append((p, asym, closure.ratio_split(p, asym)))
        sim = ms(r)
        e_sim = ms(p.ratio_at(early))
        e_th = {t: p.theory_at(t, "R", early) / p.theory_at(t, "T", early) for t in THEORIES}
        for t in THEORIES:
            if math.isfinite(e_th[t]) and math.isfinite(e_sim[0]):
                close[t][1] += 1
                close[t][0] += int(abs(e_sim[0] / e_th[t] - 1) < 0.1)
            if p.majority() == "constant_ratio" and pr[t]["ratio"]:
                late_close[t][1] += 1
                late_close[t][0] += int(abs(sim[0] / pr[t]["ratio"] - 1) < 0.2)
        tab.add(mu_text(p.mu), f"{p.eps:g}", e_sim, e_th["consistent"], sim, measured_text(p),
                *[pr[t]["ratio"] if pr[t]["ratio"] else "none (rotation survives)"
                  for t in THEORIES])
    inf_pts = [p for p in pts if p.mu == math.inf]
    inf_ok = sum(p.majority() == "constant_ratio" for p in inf_pts)
    summ = Table("fig6.agreement", ["theory", f"points (τ = {early:g})",
                                    f"sim R/T within 10 % of the theory's R/T at τ = {early:g}",
                                    "late constant-ratio points with a predicted asymptote",
                                    "late R/T within 20 % of the asymptote"],
                 {f"points (τ = {early:g})": "{:d}",
                  f"sim R/T within 10 % of the theory's R/T at τ = {early:g}": "{:d}",
                  "late constant-ratio points with a predicted asymptote": "{:d}",
                  "late R/T within 20 % of the asymptote": "{:d}"})
    for t in THEORIES:
        summ.add(t, close[t][1], close[t][0], late_close[t][1], late_close[t][0])
    return Numbers(pts=pts, tab=tab, summ=summ, close=close, late_close=late_close,
                   inf_pts=inf_pts, inf_ok=inf_ok,
                   split=closure.fig6(splits))


def fig7(res: Results) -> Numbers:
    n = curves(res, "fig7", lambda p: p.mu, lambda p: f"μ = {mu_text(p.mu)}")
    pts = n.pts
    m1 = {t: th.mu1(eps=0.97, beta0=-0.99, theory=t) for t in THEORIES}
    tmax = pts[0].tau.max()
    Tend = {p.mu: float(np.exp(np.mean(np.log(p.stack("T")[:, -1])))) for p in pts}
    Rend = {p.mu: float(geo_mean_R(p)[-1]) for p in pts}
    ttab = Table("fig7.end", ["μ", f"sim T(τ={tmax:g})", "paper T", "consistent T",
                              f"sim R(τ={tmax:g})", "paper R", "consistent R"],
                 {c: "{:.4g}" for c in (f"sim T(τ={tmax:g})", "paper T", "consistent T",
                                        f"sim R(τ={tmax:g})", "paper R", "consistent R")})
    dev_end = {t: [] for t in THEORIES}
    for p in pts:
        thT = {t: p.theory_at(t, "T", tmax) for t in THEORIES}
        thR = {t: p.theory_at(t, "R", tmax) for t in THEORIES}
        for t in THEORIES:
            dev_end[t].append(abs(Tend[p.mu] / thT[t] - 1))
        ttab.add(mu_text(p.mu), Tend[p.mu], thT["paper"], thT["consistent"],
                 Rend[p.mu] if Rend[p.mu] > 1e-299 else "0 (no rotation at μ = 0)",
                 *[thR[t] if thR[t] > 0 else "0" for t in THEORIES])
    n.aRs = [(p.mu, ms(p.exponents("R"))[0]) for p in pts if p.mu > 0]
    n.rat = []
    for p in pts:
        a = predicted(p, "consistent")
        lr = ms(p.late_ratio())[0]
        if p.mu > m1["consistent"] and a["ratio"] and math.isfinite(lr):
            n.rat.append(lr / a["ratio"])
    n.th_slow = {t: max(pts, key=lambda p: p.theory_at(t, "T", tmax)).mu for t in THEORIES}
    n.ph = {t: sum(p.majority() == predicted(p, t)["reached"] for p in pts
                   if p.majority() != "undetermined") for t in THEORIES}
    n.det = sum(p.majority() != "undetermined" for p in pts)
    n.m1, n.tmax, n.Tend, n.ttab, n.dev_end = m1, tmax, Tend, ttab, dev_end
    n.splits = {p.mu: closure.split_at(p, tmax) for p in pts}
    n.sp = closure.split_table("fig7.split", [(text, p, tmax, n.splits[p.mu])
                                              for text, p in n.named])
    return n


def fig8(res: Results) -> Numbers:
    n = one_point(res, "fig8", "cellulose acetate")
    p = n.p
    n.pr = {t: predicted(p, t) for t in THEORIES}
    size_rows = [(f"N = {k}", res.store.sweep(label(res.mode, f"fig8-N{k}")))
                 for k in res.mode.sizes]
    n.size_pts = [(t, sd.points[0]) for t, sd in size_rows if sd is not None and sd.points]
    n.st = late_table("fig8.sizes", n.size_pts + [(f"N = {p.params['n_particles']}", p)])
    return n


def fig9(res: Results) -> Numbers:
    m = res.mode
    p = res.sweep("fig8").points[0]
    tau_h = max(m.histogram_taus)
    n = int(p.params["n_particles"])
    rows: dict[str, list[float]] = {"std": [], "e5p": [], "e1": [], "e5": [], "half": []}
    for r in p.runs:
        snap = [x for x in r.snapshots() if math.isclose(x.tau, tau_h)]
        if not snap:
            continue
        w = np.linalg.norm(snap[0].w, axis=1)
        rows["std"].append(float(np.log(w[w > 0]).std()))
        c = spinner_counts(snap[0].w, 5, (0.05, 0.01))
        rows["e5p"].append(c["frac"][0.05])
        rows["e1"].append(c["frac"][0.01])
        rows["e5"].append(c["top"])
        rows["half"].append(float(c["half"]))
    st = Table("fig9.distribution", ["quantity", "simulation", "Gaussian (Maxwell) ω"],
               {"simulation": "{:.3g}", "Gaussian (Maxwell) ω": "{:.3g}"})
    st.add(f"std of ln|ω| at τ = {tau_h:g}", ms(rows["std"]), GAUSS_STD_LNW)
    st.add("share of the rotational energy in the 5 % fastest spinners", ms(rows["e5p"]),
           gauss_share(0.05))
    st.add("share in the 1 % fastest", ms(rows["e1"]), gauss_share(0.01))
    st.add("share in the 5 fastest particles", ms(rows["e5"]), gauss_share(5 / n))
    half = np.array(rows["half"]) if rows["half"] else np.array([math.nan])
    st.add("particles holding half of the rotational energy (median, range over replicas)",
           f"{np.median(half):.0f} ({half.min():.0f} to {half.max():.0f})",
           float(round(gauss_half(n))))
    taus = sorted(m.snapshot_taus)
    ovs = figures.overlaps(p.runs, taus)
    ov = Table("fig9.persistence", ["set", "snapshots", "overlap |A∩B|/|A|",
                                    "expected by chance", "overlap / chance"],
               {"overlap |A∩B|/|A|": "{:.3f}", "expected by chance": "{:.4f}",
                "overlap / chance": "{:.1f}"})
    worst: dict[str, float] = {}
    for name, frac, k in figures.FAST_SETS:
        kk = k if k is not None else max(1, int(round(frac * n)))
        chance = kk / n
        for (a, b), vals in ovs[name].items():
            mm = ms(vals)
            worst[name] = min(worst.get(name, math.inf), mm[0])
            ov.add(name, f"τ = {a:g} and {b:g}", mm, chance, mm[0] / chance)
    # DSMC at its own N (the reference, p.dsmc) and at the event-driven N (the sweep of
    # figures.same_n_key), both found as the reference is: one search of the collision rule
    d = p.dsmc
    same = (res.store.dsmc(p, n_particles=n) if d is not None
            and int(d.params["n_particles"]) != n else None)
    dsmc = [x for x in (d, same) if x is not None]
    pts = [(f"EDMD (N = {n})", p)] + [(f"DSMC (N = {x.params['n_particles']})", x)
                                      for x in dsmc]
    spin = closure.spinner_table(pts, m.spinner_taus, n)
    return Numbers(n=n, rows=rows, st=st, taus=taus, ov=ov, worst=worst, spin=spin,
                   methods=[t for t, _ in pts],
                   spin_n=int(d.params["n_particles"]) if d is not None else 0)


def fig10(res: Results) -> Numbers:
    n = curves(res, "fig10", lambda p: p.beta_min, lambda p: f"β_min = {p.beta_min:g}")
    pts = n.pts
    ref = next((p for p in pts if p.beta_min == -1.0), None)
    ref_R = geo_mean_R(ref) if ref is not None else None
    pl = Table("fig10.plateau", ["β_min", "max R", "τ at max R",
                                 "τ where R falls below ½ R(β_min = −1)",
                                 f"R/R(β_min = −1) at τ = {pts[0].tau.max():g}",
                                 "late a_R"],
               {"max R": "{:.3g}", "τ at max R": "{:.3g}",
                "τ where R falls below ½ R(β_min = −1)": "{:.3g}",
                f"R/R(β_min = −1) at τ = {pts[0].tau.max():g}": "{:.3g}",
                "late a_R": "{:.2f}"})
    ends = {}
    for p in pts:
        rmax, tmax, tend, rel = [], [], [], []
        for r in p.runs:
            i = int(np.argmax(r.R))
            rmax.append(r.R[i])
            tmax.append(r.tau[i])
            if ref_R is not None and len(ref_R) == len(r.R):
                below = np.flatnonzero((r.tau >= 1.0) & (r.R < 0.5 * ref_R))
                tend.append(r.tau[below[0]] if below.size else np.nan)
                rel.append(r.R[-1] / ref_R[-1])
        if p.beta_min == -1.0:
            ends[p.beta_min] = math.inf
            end_cell: Any = "reference (no floor)"
        elif tend and np.isfinite(tend).all():
            ends[p.beta_min] = ms(tend)[0]
            end_cell = ms(tend)
        else:
            ends[p.beta_min] = math.inf
            end_cell = f"not within the run (τ ≤ {p.tau.max():g})"
        pl.add(f"{p.beta_min:g}", ms(rmax), ms(tmax), end_cell,
               ms(rel) if rel else "n/a (no β_min = −1 run)", ms(p.exponents("R")))
    n.pl, n.ends = pl, ends
    return n


def theories(res: Results) -> Numbers:
    """Which theory the simulations follow: the evidence table over every finite-μ point and
    the grid table (median over μ at each ε)."""
    rows: list[tuple[str, Point]] = []
    rows.append(("fig. 2 soda-lime glass", res.sweep("fig2").points[0]))
    rows.append(("fig. 3 ε 0.3, μ 0.2", res.sweep("fig3").points[0]))
    rows.append(("fig. 8 cellulose acetate", res.sweep("fig8").points[0]))
    for p in sorted(res.sweep("fig7").points, key=lambda p: p.mu):
        if p.mu > 0:
            rows.append((f"fig. 7 μ = {mu_text(p.mu)}", p))
    cols = ["point", "end of run", f"mean |ΔT| paper, τ ≤ {EVIDENCE_TAU_MAX:g}",
            f"mean |ΔT| consistent, τ ≤ {EVIDENCE_TAU_MAX:g}", "mean |ΔT| paper, whole run",
            "mean |ΔT| consistent, whole run", "mean |ΔR| paper, whole run",
            "mean |ΔR| consistent, whole run", f"closer in T (τ ≤ {EVIDENCE_TAU_MAX:g})",
            "closer in T (whole run)"]
    tab = Table("theories.evidence", cols, {"end of run": "{:g}", **{c: "{:.1f}%"
                                                                      for c in cols[2:8]}})
    small = min(res.mode.sizes) if res.mode.sizes else None
    if small is not None:
        sd_small = res.store.sweep(label(res.mode, f"size{small}"))
        for p in (sd_small.points if sd_small else []):
            if p.mu != math.inf:
                rows.append((f"N = {small}: ε {p.eps:g}, μ {mu_text(p.mu)}", p))
    wins = {"early": {t: [] for t in THEORIES}, "all": {t: [] for t in THEORIES}}

    def closer(d0: float, d1: float) -> str:
        if not (math.isfinite(d0) and math.isfinite(d1)):
            return "n/a"
        if abs(d0 - d1) < 0.005:
            return "tie (< 0.5 %)"
        return "paper" if d0 < d1 else "consistent"

    for text, p in rows:
        early = [t for t in decades(p) if t <= EVIDENCE_TAU_MAX]
        allx = decades(p)
        dT0 = {t: mean_abs_dev(p, t, "T", early) for t in THEORIES}
        dT1 = {t: mean_abs_dev(p, t, "T", allx) for t in THEORIES}
        dR1 = {t: mean_abs_dev(p, t, "R", allx) for t in THEORIES}
        c0, c1 = closer(dT0["paper"], dT0["consistent"]), closer(dT1["paper"],
                                                                dT1["consistent"])
        for key, c in (("early", c0), ("all", c1)):
            if c in THEORIES:
                wins[key][c].append(text)
        tab.add(text, allx[-1], pct(dT0["paper"]), pct(dT0["consistent"]),
                pct(dT1["paper"]), pct(dT1["consistent"]), pct(dR1["paper"]),
                pct(dR1["consistent"]), c0, c1)
    grid = res.grid()
    gtab = Table("theories.grid", ["ε", "grid points", "median |ΔT| paper at τ=10",
                                   "median |ΔT| consistent at τ=10",
                                   "median |ΔT| paper at τ=100",
                                   "median |ΔT| consistent at τ=100", "closer at τ=100"],
                 {"grid points": "{:d}", **{c: "{:.1f}%" for c in (
                     "median |ΔT| paper at τ=10", "median |ΔT| consistent at τ=10",
                     "median |ΔT| paper at τ=100", "median |ΔT| consistent at τ=100")}})
    grid_wins = {t: 0 for t in THEORIES}
    for e in sorted(set(p.eps for p in grid)):
        sel = [p for p in grid if p.eps == e and p.mu != math.inf]
        cells = []
        med100 = {}
        for tau in (10.0, 100.0):
            for t in THEORIES:
                vals = [abs(float(np.nanmean(p.deviation(t, "T", tau)))) for p in sel]
                vals = [x for x in vals if math.isfinite(x)]
                mval = float(np.median(vals)) if vals else math.nan
                cells.append(pct(mval))
                if tau == 100.0:
                    med100[t] = mval
        closest = min(THEORIES, key=lambda t: med100[t])
        grid_wins[closest] += 1
        gtab.add(f"{e:g}", len(sel), *cells, closest)
    sx = max_dev_to_1e4(res.sweep("fig2").points[0])
    nw = {k: {t: len(v) for t, v in w.items()} for k, w in wins.items()}
    paper_wins = sorted(set(wins["early"]["paper"]) | set(wins["all"]["paper"]))
    return Numbers(rows=rows, tab=tab, gtab=gtab, grid_wins=grid_wins, sx=sx, nw=nw,
                   paper_wins=paper_wins)


def sizes(res: Results) -> Table | None:
    """The finite-size check: every (eps, mu) of it at each N and at the grid's N."""
    m = res.mode
    if not m.sizes:
        return None
    big = {(p.eps, p.mu): p for p in res.grid()}
    tab = Table("sizes", ["ε", "μ", "N", "a_T (late)", f"R/T at τ={figures.EARLY_TAU:g}",
                          "late R/T", "consistent asymptote", "ΔT paper at τ=1000",
                          "ΔT consistent at τ=1000", "measured (late)"],
                {"a_T (late)": "{:.2f}", f"R/T at τ={figures.EARLY_TAU:g}": "{:.3g}",
                 "late R/T": "{:.3g}", "consistent asymptote": "{:.3g}",
                 "ΔT paper at τ=1000": "{:+.0f}%",
                 "ΔT consistent at τ=1000": "{:+.0f}%", "N": "{:d}"})
    for e in m.size_eps:
        for mu in m.size_mu:
            series = [(n, p) for n in m.sizes
                      if (p := res.size_point(n, e, mu)) is not None]
            if (e, mu) in big:
                series.append((int(big[(e, mu)].params["n_particles"]), big[(e, mu)]))
            for n, p in sorted(series, key=lambda x: x[0]):
                a = predicted(p, "consistent")
                tab.add(f"{e:g}", mu_text(mu), n, ms(p.exponents("T")),
                        ms(p.ratio_at(figures.EARLY_TAU)), ms(p.late_ratio()),
                        a["ratio"] if a["ratio"] else "none (rotation survives)",
                        ms_pct(p.deviation("paper", "T", 1000.0)),
                        ms_pct(p.deviation("consistent", "T", 1000.0)), measured_text(p))
    return tab
