"""The verdict rules of the reproduction report: from the numbers of one figure
(``reproduce.evidence``), whether the paper's claim is reproduced, reproduced in part, or differs,
and the sentence that says so.  Every verdict starts with "reproduced" or "differs"."""
from __future__ import annotations

import math

import numpy as np

from . import closure
from .evidence import (GAUSS_STD_LNW, PAPER_NUMBERS, Numbers, gauss_share, measured_text,
                       predicted)
from .figures import EARLY_TAU, THEORIES, Mode, mu_text
from .tables import NO_SE, ms, pct

FIG1 = "reproduced (a definition: theory only, no simulation to test)"


def split_clause(splits) -> str:
    """The closure/spatial split of a figure's deviation at its late times, for a verdict."""
    splits = [s for s in splits if s is not None]
    if not splits:
        return "; no DSMC reference stored, so the deviation is not split"
    dom = closure.dominant(splits[-1])
    return ("; split T_sim/T_th = (1 + closure)(1 + spatial), closure = DSMC vs theory, "
            "spatial = EDMD vs DSMC, mean ± SE: " + "; ".join(closure.split_text(s)
                                                           for s in splits)
            + f" (the larger part of T's deviation from the consistent theory at the end: "
              f"{dom})")


def fig2(n: Numbers) -> str:
    return _fig2(n) + split_clause(n.splits)


def _fig2(n: Numbers) -> str:
    p, mx = n.p, n.mx
    good = {t: max(mx[t].values()) < 0.10 for t in THEORIES}
    meas = p.majority()
    aT = ms(p.exponents("T"))[0]
    qual = meas == "constant_ratio" and abs(aT + 2) < 0.2
    if qual and good["consistent"] and not good["paper"]:
        return ("reproduced against the consistent theory; the printed (paper) theory differs by "
                f"up to {pct(mx['paper']['T']):.0f} % in T")
    if qual and good["paper"]:
        return "reproduced"
    if qual:
        return "reproduced qualitatively (Haff decay, constant R/T); both theories off by > 10 %"
    return f"differs: measured {meas}, a_T = {aT:.2f}"


def _small_box_note(small: Numbers | None) -> str:
    if small is None:
        return ""
    aT, d = small.aT, small.dT
    return (f"; at N = {small.n} T ~ τ⁻² holds (a_T = {aT[0]:.2f} ± {aT[1]:.2f}) and T is "
            f"{d['paper']:+.0f} % (paper) / {d['consistent']:+.0f} % (consistent) off at "
            f"τ = 1000")


def fig3(n: Numbers) -> str:
    return _fig3(n) + split_clause(n.splits)


def _fig3(n: Numbers) -> str:
    p, aT, aR, sT, devR = n.p, n.aT, n.aR, n.sT, n.devR
    allsurv = p.measured().get("surviving_rotation", 0) == p.n
    if allsurv and abs(aR) < 0.3 and abs(aT + 2) < 0.2:
        v = "reproduced"
        if min(devR.values()) > 0.2:
            v += (f" qualitatively; the plateau value of R is off by "
                  f"{pct(min(devR.values())):.0f} % or more from both theories")
        return v
    if allsurv and abs(aR) < 0.3:
        return (f"reproduced in part: the rotation survives (a_R = {aR:.3f}), but T decays more "
                f"slowly than τ⁻² (a_T = {aT:.2f} ± {sT:.2f}) and lies "
                f"{pct(np.nanmean(p.deviation('paper', 'T', 1000.0))):.0f} % above the paper's "
                f"theory at τ = 1000: the homogeneous state of this strongly inelastic gas breaks "
                f"up (see the finite-size check)" + _small_box_note(n.small))
    return f"differs: {measured_text(p)}, a_T = {aT:.2f}, a_R = {aR:.2f}"


def fig4(n: Numbers, mode: Mode) -> str:
    pts, agree, wrong = n.pts, n.agree, n.wrong
    frac = {t: agree[t][0] / agree[t][1] if agree[t][1] else 0.0 for t in THEORIES}
    best = max(THEORIES, key=lambda t: frac[t])
    if frac[best] >= 0.8:
        other = [t for t in THEORIES if t != best][0]
        v = (f"reproduced: the measured phases follow the {best} theory's μ₁ line "
             f"({agree[best][0]}/{agree[best][1]} points, the other theory "
             f"{agree[other][0]}/{agree[other][1]})")
        if frac["paper"] == frac["consistent"]:
            v = (f"reproduced: {agree[best][0]}/{agree[best][1]} grid points agree with both "
                 "theories (the grid does not separate them)")
    else:
        v = (f"differs: at most {agree[best][0]}/{agree[best][1]} grid points agree with a "
             "theory's phase")
    v += f"; {n.und} of {len(pts)} points undetermined at τ = {mode.tau['grid']:g}"
    if wrong[best]:
        v += (f"; disagreements with {best} (ε, μ: measured): " + ", ".join(wrong[best]))
        inter = sum(1 for p in pts if p.majority() != "undetermined"
                    and predicted(p, best)["reached"] != p.majority()
                    and predicted(p, best)["phase"] == "intermediate")
        v += (f" ({inter} of these {len(wrong[best])} lie in the {best} theory's intermediate "
              f"phase, where R(0) = 0 should reach the smaller zero of f)")
    c = n.split.counts[best]
    if c["dsmc_det"] or c["wrong"]:
        v += (f"; DSMC (no spatial correlations) shows the {best} theory's phase at "
              f"{c['dsmc_ok']}/{c['dsmc_det']} determined points; of the {c['wrong']} EDMD "
              f"disagreements DSMC has the EDMD phase at {c['closure']} (closure) and the "
              f"theory's at {c['spatial']} (spatial), {c['other']} undetermined")
    return v


def fig5(n: Numbers) -> str:
    ok = all(abs(n.vals["paper"][k] - v) < 1e-5 for k, v in PAPER_NUMBERS.items())
    return ("reproduced: the printed theory gives the paper's μ₁ and μ₂ to all printed digits; "
            "the consistent theory moves them" if ok else
            "differs: the printed theory does not give the paper's numbers")


def fig6(n: Numbers) -> str:
    early = EARLY_TAU
    close, late_close = n.close, n.late_close
    frac = {t: close[t][0] / close[t][1] if close[t][1] else 0 for t in THEORIES}
    best = max(THEORIES, key=lambda t: frac[t])
    lbest = max(late_close[t][0] for t in THEORIES)
    lden = max(late_close[t][1] for t in THEORIES)
    v = (f"at τ = {early:g} the simulated R/T is within 10 % of the {best} theory at "
         f"{close[best][0]}/{close[best][1]} points; but late in the run the large system "
         f"leaves the homogeneous state: late R/T within 20 % of an asymptote at only "
         f"{lbest}/{lden} constant-ratio points, μ = ∞ keeps a constant ratio at "
         f"{n.inf_ok}/{len(n.inf_pts)} ε but mostly well below the predicted value")
    sp = n.split
    if sp.both:
        v += (f"; split of the late R/T at the {sp.both} points where EDMD and DSMC both keep "
              f"a constant ratio: median |closure| (DSMC vs the consistent asymptote) "
              f"{pct(sp.med['closure']):.0f} %, median |spatial| (EDMD vs DSMC) "
              f"{pct(sp.med['spatial']):.0f} % (spatial the larger at {sp.n_spatial}); at "
              f"τ = {early:g} median |spatial| {pct(sp.med['early_spatial']):.1f} %")
    return ("reproduced at early times, differs late: " if frac[best] >= 0.6 else
            "differs: ") + v


def fig7(n: Numbers) -> str:
    aRs, rat, m1, Tend = n.aRs, n.rat, n.m1, n.Tend
    mono_R = all(b[1] <= a[1] + 0.02 for a, b in zip(aRs, aRs[1:]))
    r_text = (f"The late exponent of R {'falls' if mono_R else 'does not fall'} "
              f"monotonically with μ (a_R from {aRs[0][1]:.2f} at μ = {mu_text(aRs[0][0])} "
              f"to {aRs[-1][1]:.2f} at μ = ∞)")
    if rat:
        r_text += (f"; above the consistent μ₁ the late R/T is {min(rat):.2g} to "
                   f"{max(rat):.2g} times the consistent asymptote")
    slowest = max(Tend, key=Tend.get)
    mx = {t: max(n.dev_end[t]) for t in THEORIES}
    v = (f"T decays slowest at μ = {mu_text(slowest)} (the paper's theory: at μ = "
         f"{mu_text(n.th_slow['paper'])}, the consistent theory: at μ = "
         f"{mu_text(n.th_slow['consistent'])}); at τ = {n.tmax:g} T is within "
         f"{pct(mx['consistent']):.1f} % of the consistent theory for every μ, the paper's "
         f"theory is up to {pct(mx['paper']):.0f} % off. " + r_text)
    first_above = {t: next((mu for mu in sorted(Tend) if mu > m1[t]), None) for t in THEORIES}
    ok_t = [t for t in THEORIES if first_above[t] == slowest]
    v += (f". Measured late behaviour agrees with the predicted phase at {n.ph['paper']}/{n.det} "
          f"(paper) and {n.ph['consistent']}/{n.det} (consistent) μ")
    v += _fig7_split(n)
    if ok_t:
        return (f"reproduced with the {' and '.join(ok_t)} theory's μ₁ "
                f"({', '.join(f'{m1[t]:.4f}' for t in ok_t)}): the slowest decay of T is at the "
                f"first simulated μ above it. ") + v
    return "differs: " + v


def _fig7_split(n: Numbers) -> str:
    """The range over μ of T's closure and spatial parts at the end of the run."""
    got = {mu: s["theory"]["consistent"]["T"] for mu, s in n.splits.items()
           if s is not None and "consistent" in s["theory"]}
    if not got:
        return "; no DSMC reference stored, so the deviation is not split"

    def rng(part: str) -> str:
        v = [x[part] for x in got.values() if math.isfinite(x[part][0])]
        if not v:
            return "n/a"
        lo, hi = min(v, key=lambda x: x[0]), max(v, key=lambda x: x[0])
        known = [x[1] for x in v if math.isfinite(x[1])]  # a missing SE is not a zero one
        se = f"SE ≤ {pct(max(known)):.1f} %" if known else f"SE {NO_SE}"
        if known and len(known) < len(v):
            se += f", {NO_SE} at {len(v) - len(known)} of {len(v)} μ"
        return f"{pct(lo[0]):+.1f} to {pct(hi[0]):+.1f} % ({se})"

    s0 = next(s for s in n.splits.values() if s is not None)
    return (f". Split at τ = {n.tmax:g} over the {len(got)} μ (EDMD {s0['replicas']} replicas, "
            f"DSMC {s0['dsmc_replicas']} at N = {s0['dsmc_n']}): T's closure part (DSMC vs "
            f"consistent) {rng('closure')}, its spatial part (EDMD vs DSMC) {rng('spatial')}")


def fig8(n: Numbers) -> str:
    p = n.p
    maj = p.majority()
    both_ratio = all(n.pr[t]["reached"] == "constant_ratio" for t in THEORIES)
    if maj == "surviving_rotation" and both_ratio:
        v = ("reproduced: both theories predict a constant ratio, the simulations show "
             "persistent rotation")
    elif maj == "surviving_rotation":
        v = "reproduced in part: the simulations show persistent rotation"
    else:
        v = (f"differs: the simulations show {maj.replace('_', ' ')} "
             f"({measured_text(p)}), not persistent rotation")
    if n.size_pts:
        v += "; in smaller boxes: " + ", ".join(
            f"{t}: {measured_text(q)}" for t, q in n.size_pts)
    if n.p.dsmc is not None:
        v += f"; DSMC: {measured_text(n.p.dsmc)}"
    return v + split_clause(n.splits)


def fig9(n: Numbers) -> str:
    rows, worst, size = n.rows, n.worst, n.n
    e5 = ms(rows["e5"])[0]
    top5 = ms(rows["e5p"])[0]
    sd_ln = ms(rows["std"])[0]
    ok1 = e5 > 0.5
    ok2 = worst.get("5 fastest", 0.0) > 0.5
    parts = [f"the 5 fastest particles hold {pct(e5):.0f} % of the rotational energy "
             f"(Gaussian: {pct(gauss_share(5 / size)):.1f} %; the 5 % fastest "
             f"{pct(top5):.0f} %), while the bulk of ln|ω| is about as wide as a Gaussian's "
             f"(std {sd_ln:.2f} vs {GAUSS_STD_LNW:.2f})",
             f"the 5 fastest stay the same particles (overlap ≥ {worst.get('5 fastest', 0):.2f}"
             f" between snapshots, chance {5 / size:.4f}), the top-5 % set is reshuffled "
             f"(overlap {worst.get('top 5 %', 0):.2f}, chance 0.05)"]
    sp = n.spin
    for method in n.methods:
        got = [(t, r) for (m, t), r in sp.rows.items() if m == method]  # in tau order
        if got:
            parts.append(f"{method}: at τ = " + ", ".join(f"{t:g}" for t, _ in got)
                         + " half of R is held by " + ", ".join(
                             f"{r['half']:.4g} ({r['half_frac']:.2g} % of N)" for _, r in got)
                         + f" particles, the fastest {pct(sp.f_ref):.3g} % hold " + ", ".join(
                             f"{pct(r['ref'][0]):.0f} ± {pct(r['ref'][1]):.0f} %" for _, r in got)
                         + " of R")
    parts.append(f"Gaussian ω: {sp.gauss_half_pct:.3g} % of N hold half, the fastest "
                 f"{pct(sp.f_ref):.3g} % hold {pct(sp.gauss_ref):.1f} % (medians of the "
                 "replicas for the particles holding half)")
    parts.append(_spinner_origin(n))
    return ("reproduced: " if ok1 and ok2 else "reproduced in part: " if ok1 or ok2 else
            "differs: ") + "; ".join(parts)


def _spinner_origin(n: Numbers) -> str:
    """Closure or spatial? The share of R of the fastest 5/N_EDMD at the last spinner time in
    DSMC at the event-driven N against the event-driven runs."""
    rows = n.spin.rows
    last = max((t for _, t in rows), default=None)
    edmd = rows.get((n.methods[0], last))
    same = next((r for (m, t), r in rows.items() if t == last and m != n.methods[0]
                 and r["n"] == n.n), None)
    if edmd is None or same is None:
        return "no DSMC run at the event-driven N to tell closure from spatial"
    d, e = same["ref"][0], edmd["ref"][0]
    kind = ("a Boltzmann-level effect (closure: the homogeneous kinetic equation makes them "
            "without any spatial correlation, and the Gaussian closure cannot hold them)"
            if d >= 0.5 else "not reproduced by the homogeneous kinetic equation (spatial)")
    return (f"at τ = {last:g} the fastest {pct(n.spin.f_ref):.3g} % hold {pct(d):.0f} % of R "
            f"in DSMC at N = {n.n} and {pct(e):.0f} % in EDMD: the fast spinners are {kind}")


def fig10(n: Numbers) -> str:
    pts, ends = n.pts, n.ends
    floor = [p for p in pts if -1 < p.beta_min]
    decays = [p for p in floor if ms(p.exponents("R"))[0] < -1.5]
    order = [ends[p.beta_min] for p in pts if p.beta_min < p.beta0]
    mono = all(a >= b for a, b in zip(order, order[1:]))
    none_ = [p for p in pts if p.beta_min == -1.0]
    surv = bool(none_) and none_[0].majority() == "surviving_rotation"
    v = (f"{len(decays)}/{len(floor)} floors β_min > −1 reach the late R ~ τ⁻² decay "
         f"(a_R < −1.5) by τ = {pts[0].tau.max():g}; the departure from the floorless curve "
         f"comes {'later' if mono else 'not monotonically later'} as β_min → −1 (β_min < β₀); "
         f"β_min = −1 "
         f"{'keeps' if surv else 'does not keep'} its rotation")
    return ("reproduced: " if mono and surv and len(decays) == len(floor) else
            "reproduced in part: " if mono and surv else "differs: ") + v
