"""Regenerate the reproduction report and its figures from the database alone.

    python -m reproduce.report            # data/reproduction.db -> docs/REPRODUCTION.md, docs/reproduction/
    python -m reproduce.report --quick    # data/reproduction-quick.db -> docs/reproduction-quick/

Every number comes from the stored results (read through ``roughgas_service.storage`` by
``reproduce.data``) and from the theory evaluated on the stored tau grids; nothing is taken from
a running server or from memory of a run.  Besides the Markdown report, ``tables.json`` in the
figure folder holds every table (numbers as numbers, missing values as strings that say why).
The tables and numbers are computed in ``reproduce.evidence``, the verdicts decided in
``reproduce.verdicts``; this module writes the prose around them.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from roughgas_service import theory as th

from . import evidence, figures, verdicts
from .data import Store
from .evidence import EVIDENCE_TAU_MAX, predicted, window
from .figures import FULL, QUICK, Mode, mu_text
from .tables import NO_SE, Table, pct

ROOT = Path(__file__).resolve().parent.parent

SPLIT_NOTE = ("The deviation from each theory split (`roughgas_service.boltzmann.split`): "
              "T_sim/T_th = (1 + closure)(1 + spatial), closure = DSMC/theory − 1 (the Gaussian "
              "closure's error), spatial = EDMD/DSMC − 1 (velocity correlations, clusters); mean "
              "± standard error of the replica means (the broad lines of the figure are the "
              f"DSMC mean; ± {NO_SE} where a side has one replica and so no standard error):")


# ============================================================================ the report
class Report:
    def __init__(self, store: Store, mode: Mode, fig_dir: Path, md_path: Path):
        self.mode = mode
        self.results = evidence.Results(store, mode)
        self.tables: dict[str, Table] = {}
        self.verdicts: list[tuple[str, str, str]] = []
        self.parts: list[str] = []
        self.rel = os.path.relpath(fig_dir, md_path.parent)

    def table(self, t: Table, details: str | None = None) -> str:
        self.tables[t.name] = t
        md = t.markdown()
        if details:
            return f"<details><summary>{details}</summary>\n\n{md}\n\n</details>\n"
        return md + "\n"

    def add(self, text: str) -> None:
        self.parts.append(text.strip("\n") + "\n")

    def image(self, key: str) -> str:
        fname = dict(figures.FIGURES)[key]
        return f"![{key}]({self.rel}/{fname})"

    def verdict(self, fig: str, claim: str, verdict: str) -> str:
        self.verdicts.append((fig, claim, verdict))
        return f"**Verdict: {verdict}**\n"

    def split_and_verdict(self, sp: Table, fig: str, claim: str, verdict: str,
                          details: str | None = None) -> str:
        """The end of a figure's section with a closure/spatial split: SPLIT_NOTE, the split
        table ``sp`` (folded under ``details`` if given) and the verdict."""
        return f"{SPLIT_NOTE}\n\n{self.table(sp, details)}\n{self.verdict(fig, claim, verdict)}"

    # -------------------------------------------------------------- sections
    def header(self) -> None:
        m = self.mode
        s = evidence.run_stats(self.results)
        n_jobs, kernel, when, busy, cpu = s.n_jobs, s.kernel, s.when, s.busy, s.cpu
        names = {"fig2": "figure 2", "fig3": "figure 3", "grid": "the grid",
                 "fig7": "figure 7", "fig8": "figures 8 and 9"}
        dsmc_text = "; ".join(f"{names[k]}: N = {n:,}, {r} replicas".replace(",", " ")
                              for k, (n, r) in m.dsmc.items()) or "none"
        cmd = ("make reproduce   # = .venv/bin/python -m reproduce.run" if m.name == "full" else
               "make reproduce-quick   # = .venv/bin/python -m reproduce.run --quick")
        quick_note = ("" if m.name == "full" else
                      "\n> **This is the quick smoke-test run** (small N, short runs, 2 replicas): "
                      "it checks the pipeline, not the physics. The verdicts below are computed "
                      "by the same rules as for the full run but on far too little data to mean "
                      "anything; see `docs/REPRODUCTION.md` for the real reproduction.\n")
        self.add(f"""
# Reproducing Herbst, Huthmann and Zippelius (2000) with roughgas
{quick_note}
This report redoes every figure of *Dynamics of inelastically colliding spheres with Coulomb
friction: relaxation of translational and rotational energy* (O. Herbst, M. Huthmann and
A. Zippelius, 2000; the text is in `../shared/paper/`, our conventions and the misprints we found
in `../shared/paper/NOTES.md`) with roughgas: event-driven simulations of N rough, inelastic
spheres in a periodic box, run as sweeps by the roughgas service, and the homogeneous-cooling-state
(HCS) theory of the paper beside them. The paper has no data files, only the figures' captions and
text; the claims quoted below are the paper's words, and every number is computed from the
stored simulation results.

**The model in brief.** Two spheres collide with Walton's rule: the normal relative velocity of
the contact point is reversed and multiplied by ε (normal restitution); its tangential part by
β(γ) = min(β₀, −1 − ((1+q)/q)(1+ε) μ cot γ), which is Coulomb sliding with friction coefficient
μ for glancing impacts and a constant β₀ for sticking ones (γ is the impact angle). T and R are
the translational and rotational temperatures in units of T(0), τ the reduced time (about 3/4
of a collision per particle per unit τ at the start). Every run starts from R(0) = 0, T(0) = 1, after
{m.equilibration:g} elastic, smooth collisions per particle (the paper's equilibration).
"Late-time" numbers are taken over the last decade of each run, a_T = d ln T / d ln τ and
a_R = d ln R / d ln τ (Haff's law: −2), and the *measured* behaviour is "constant ratio" (R and
T decay together), "surviving rotation" (R decays at most half as fast as T on a log scale) or
"undetermined" (in between, or not yet cooling); see `service/roughgas_service/analysis.py`.

**Two theories.** The paper's translational HCS equation is not the Gaussian average of its own
collision rule (NOTES.md, item 1). roughgas evaluates both: `paper` (the equations as printed;
it reproduces the paper's numbers) and `consistent` (corrected). Which one the simulations follow
is settled in [the section on the two theories](#the-two-theories).

## How this was produced

```sh
{cmd}
.venv/bin/python -m reproduce.report{'' if m.name == 'full' else ' --quick'}   # redraws figures and this report from the database alone
```

`reproduce/run.py` starts `roughgas-server` with 2 worker processes on its own database
(`data/reproduction{'' if m.name == 'full' else '-quick'}.db`), submits the sweeps of
`reproduce/figures.py` with the roughgas client, waits for them and calls `reproduce/report.py`,
which reads the stored results through `roughgas_service.storage`. A second run finds every job
in the database (the service deduplicates identical jobs) and only redraws.

* N = {m.n_particles} particles, volume fraction φ = (π/6) a³ N/V = {figures.PHI} (the paper's
  "ρ = 0.101", NOTES.md), q = {figures.Q}, t_c = 1e-5 (the t_c model against inelastic collapse).
* Replicas (independent seeds, derived from sweep seed {figures.SEED} by the service): {m.replicas}
  for figures 2, 3, 8 and 9, {m.curve_replicas} per curve of figure 7 and {m.floor_replicas} of
  figure 10, {m.grid_replicas}
  per point of the (ε, μ) grid of figures 4 and 6.
* Runs end at τ = {m.tau['fig2']:g} (figure 2), {m.tau['fig3']:g} (3), {m.tau['grid']:g}
  (grid of 4 and 6), {m.tau['fig7']:g} (7), {m.tau['fig8']:g} (8, 9), {m.tau['fig10']:g} (10),
  sampled {m.per_decade} times per decade from τ = 0.01.
* Boltzmann level (not in the paper): beside figures 2, 3, 7, 8 and the grid of 4 and 6 a DSMC
  sweep of the homogeneous Boltzmann-Enskog equation with the same collision rule and the same
  τ grid (`method` "dsmc", docs/DSMC.md): {dsmc_text}. It has the theory's molecular chaos
  without its Gaussian closure, so it splits each deviation from theory into a closure part
  (theory vs DSMC) and a spatial part (DSMC vs EDMD).
* Finite-size check (not in the paper): N = {', '.join(str(n) for n in m.sizes) or 'none'} for
  figure 8's parameters and for ε ∈ {{{', '.join(f'{e:g}' for e in m.size_eps)}}} ×
  μ ∈ {{{', '.join(mu_text(x) for x in m.size_mu)}}} at the grid's settings.
* {n_jobs} distinct jobs, kernel {', '.join(sorted(kernel))}, first submitted {when}; the
  workers were busy for {busy:.0f} s of wall time ({busy / 60:.1f} min) and {cpu:.0f} s of worker
  time in all (from the jobs' stored timestamps; starting the server and drawing add about
  a minute).
* Spread: bands in the figures are the range over replicas, markers their geometric mean; the
  DSMC curve (broad translucent line, "Boltzmann (DSMC)") is the arithmetic mean over its
  replicas with a ±2 SE band; "a ± b" in the tables is the mean and standard deviation over
  replicas, except in the split tables and clauses, where b is the standard error; "a ± {NO_SE}"
  is a standard error that is missing (a mean over one replica has none), never a zero one.
""")

    def fig1(self) -> str:
        tab = evidence.fig1()
        return f"""
## Figure 1: β(γ)

*Paper:* "β(γ) for different values of μ; ε = 0.5, β₀ = 0.5"; μ → 0 gives smooth spheres, μ → ∞
a constant tangential restitution.

{self.image('fig1')}

*roughgas:* the same function (`roughgas_service.theory.beta`, the rule the kernel applies; the
kernel's collision tests check it collision by collision). Sliding (β = β*, rising linearly
in the cotangent's magnitude from −1 at grazing incidence γ = π/2) below the limiting angle γ₀,
sticking (β = β₀) above it:

{self.table(tab)}
{self.verdict('1', 'β(γ) for several μ', verdicts.FIG1)}"""

    def fig2(self) -> str:
        n = evidence.fig2(self.results)
        p, lt, dv, mx = n.p, n.lt, n.dv, n.mx
        v = verdicts.fig2(n)
        return f"""
## Figure 2: soda-lime glass (ε = 0.97, μ = 0.092, β₀ = 0.44)

*Paper:* "good agreement is found for the whole cooling range. For short times there is a linear
change of both temperatures, whereas in the asymptotic state both temperatures decay like t⁻²
according to Haff's law. In the asymptotic state the ratio of rotational and translational
temperature is constant in time."

{self.image('fig2')}

*roughgas:* late-time behaviour ({window(p)}):

{self.table(lt)}
Deviation of the simulation from each theory, (simulation − theory)/theory, mean ± std over
replicas:

{self.table(dv)}
Largest deviation of the replica-mean curve from theory for 1 ≤ τ ≤ 10⁴: paper
{pct(mx['paper']['T']):.1f} % in T and {pct(mx['paper']['R']):.1f} % in R; consistent
{pct(mx['consistent']['T']):.1f} % in T and {pct(mx['consistent']['R']):.1f} % in R. The paper's
theory predicts the rough phase (one zero of f, R/T → {predicted(p, 'paper')['ratio']:.4f}); the
consistent one the intermediate phase with R(0) = 0 below its larger zero, hence the same
constant-ratio asymptote (R/T → {predicted(p, 'consistent')['ratio']:.4f}).

{self.split_and_verdict(n.sp, '2', 'soda-lime glass: Haff decay, constant R/T, theory agrees', v)}"""

    def fig3(self) -> str:
        n = evidence.fig3(self.results)
        p, lt, dv, devT, devR = n.p, n.lt, n.dv, n.devT, n.devR
        v = verdicts.fig3(n)
        return f"""
## Figure 3: surviving rotation (ε = 0.3, μ = 0.2, β₀ = 0.5)

*Paper:* "the rotational energy survives and only the translational energy decays like t⁻²
(Haff's law)"; "Analytical theory and simulation agree well in this range of parameters, too."
Both theories put this point deep in the smooth phase (μ₁(0.3) = {th.mu1(eps=0.3, beta0=0.5):.3f}
paper, {th.mu1(eps=0.3, beta0=0.5, theory='consistent'):.3f} consistent).

{self.image('fig3')}

*roughgas:* ({window(p)})

{self.table(lt)}
{self.table(dv)}
Mean |deviation| over τ = 1, 10, 100, 1000: T {pct(devT['paper']):.1f} % (paper),
{pct(devT['consistent']):.1f} % (consistent); R {pct(devR['paper']):.1f} % (paper),
{pct(devR['consistent']):.1f} % (consistent).

{self.split_and_verdict(n.sp, '3', 'rotation survives, T ~ τ⁻²', v)}"""

    def fig4(self) -> str:
        m = self.mode
        n = evidence.fig4(self.results)
        pts, grid_tab, sm = n.pts, n.grid_tab, n.sm
        v = verdicts.fig4(n, m)
        return f"""
## Figure 4: phase diagram (β₀ = 0.5)

*Paper:* transition lines μ₁(ε) and μ₂(ε) for β₀ = 0.5; below μ₁ the rotational energy survives
(smooth phase), above μ₂ R/T tends to a constant (rough phase), and in between (intermediate)
the initial ratio decides; with R(0) = 0 the smaller zero of f is reached, so the transition seen
from R(0) = 0 is at μ₁. The caption's "μ₁ → μ₂ as β₀ → 1" should read β₀ → −1 (NOTES.md, item 5);
μ₂ = √((1−ε)/(2(1+ε))) as printed becomes √((1−ε)/(1+ε)) in the consistent theory (item 1).

{self.image('fig4')}

*roughgas:* {len(pts)} grid points, {m.grid_replicas} replicas each, run to τ = {m.tau['grid']:g}.
Each cell gives the measured behaviour of every replica (R: constant ratio, S: surviving rotation,
?: undetermined) and, in brackets, what the paper's (p) and the consistent (c) theory predict from
R(0) = 0 and the majority phase of the DSMC replicas (the small dots of the figure):

{self.table(grid_tab)}
{self.table(sm)}
Where the event-driven phase differs from a theory's, does the homogeneous Boltzmann equation
(DSMC) side with the simulation (the theory's Gaussian closure misplaces the boundary) or with
the theory (the spatial correlations of the box change the phase)?

{self.table(n.split.tab)}
{self.verdict('4', 'phase diagram μ₁(ε), μ₂(ε) and the phases simulations show', v)}"""

    def fig5(self) -> str:
        n = evidence.fig5()
        tab, ztab = n.tab, n.ztab
        v = verdicts.fig5(n)
        return f"""
## Figure 5: g(x) (ε = 0.9, β₀ = 0.5)

*Paper:* g(x) = x f(x) has no zero for μ < μ₁, two zeros for μ₁ < μ < μ₂, one for μ > μ₂;
"In this case μ₁ = 0.08507 and μ₂ = 0.16222". In f(x) the symbol is η, not η₀ (NOTES.md, item
2); μ₁ needs the *global* maximum of g over x > 1 (item 3).

{self.image('fig5')}

*roughgas (theory only):*

{self.table(tab)}
{self.table(ztab)}
{self.verdict('5', 'g(x): zero, two or one zeros; μ₁ = 0.08507, μ₂ = 0.16222', v)}"""

    def fig6(self) -> str:
        m = self.mode
        n = evidence.fig6(self.results)
        pts, tab, summ = n.pts, n.tab, n.summ
        v = verdicts.fig6(n)
        return f"""
## Figure 6: asymptotic R/T against ε (β₀ = 0.5)

*Paper:* "For large μ there exists a constant ratio for all 0 ≤ ε ≤ 1. For small μ, however,
there is a critical ε such that for smaller ε the rotational energy survives while the
translational energy decays like t⁻²." (The paper plots the theory only.)

{self.image('fig6')}

*roughgas:* two simulated ratios per point: R/T at τ = {figures.EARLY_TAU:g} (filled markers;
about 20 collisions per particle, when the theory's ratio has nearly converged) and the geometric
mean of R/T over the last decade of the run (open markers, τ ∈ [{m.tau['grid'] / 10:g},
{m.tau['grid']:g}]); where the rotation survives the late value is not an asymptote (R/T still
grows; open triangles). At N = {pts[0].params['n_particles']} the late ratios fall well below the
theory even at μ = ∞ (constant β₀, where the two theories coincide): the homogeneous cooling
state of the periodic box breaks up at late times (see the finite-size check below, where
smaller systems keep the theory's ratio).

{self.table(summ)}
{self.table(tab, 'all points (click to open)')}
The late R/T split (stars in the figure: DSMC): closure = DSMC late R/T / consistent asymptote
− 1, spatial = EDMD late R/T / DSMC late R/T − 1 (mean ± SE over replicas); the last but one
column is the spatial part of R/T at τ = {figures.EARLY_TAU:g}:

{self.table(n.split.tab, 'the split at every point (click to open)')}
{self.verdict('6', 'asymptotic R/T against ε for several μ', v)}"""

    def fig7(self) -> str:
        n = evidence.fig7(self.results)
        pts, lt, dv, m1, ttab = n.pts, n.lt, n.dv, n.m1, n.ttab
        v = verdicts.fig7(n)
        claim = "crossover in μ: R survives below μ₁, decays above; T slowest at μ₁⁺"
        folded = f"the split at τ = {n.tmax:g} for every μ (click to open)"
        return f"""
## Figure 7: crossover in μ (ε = 0.97, β₀ = −0.99)

*Paper:* "For small μ the translational energy is almost the same as that for smooth spheres and
the rotational energy is constant for long times. For μ > μ₁ the rotational energy decays, the
sooner the larger μ. The decay of the translational energy is slowest for μ → μ₁⁺. As μ → ∞ it
approaches the curve for constant tangential restitution." μ₁ = 0.08717 (printed theory; roughgas
{m1['paper']:.5f}); the consistent theory has μ₁ = {m1['consistent']:.5f}. Near β₀ = −1 the
tangency of g sits at very large x (NOTES.md, item 3), so the approach to the asymptote is slow.

{self.image('fig7')}

*roughgas:* ({window(pts[0])})

{self.table(lt)}
Energies at the end of the run (replica geometric means) against both theories:

{self.table(ttab)}
{self.table(dv, 'deviations from theory at τ = 1, 10, 100, 1000 (click to open)')}
{self.split_and_verdict(n.sp, '7', claim, v, folded)}"""

    def fig8(self) -> str:
        n = evidence.fig8(self.results)
        p, lt, dv, pr, st = n.p, n.lt, n.dv, n.pr, n.st
        v = verdicts.fig8(n)
        return f"""
## Figure 8: cellulose acetate (ε = 0.87, μ = 0.25, β₀ = 0.43)

*Paper:* "theory predicts a constant ratio for translational and rotational energies, whereas
simulations show a time persistent rotational energy." The text calls these parameters
intermediate; under the printed theory μ = 0.25 > μ₂(0.87) = {th.mu2(eps=0.87):.3f} is the rough
phase, under the consistent one (μ₂ = {th.mu2(eps=0.87, theory='consistent'):.3f}) it is
intermediate (NOTES.md, item 7). Either way, from R(0) = 0 both predict a constant ratio: paper
R/T → {pr['paper']['ratio']:.4f} ({pr['paper']['phase']}), consistent R/T →
{pr['consistent']['ratio']:.4f} ({pr['consistent']['phase']}, larger zero
{th.zeros(eps=0.87, mu=0.25, beta0=0.43, theory='consistent')[-1]:.4g}).

{self.image('fig8')}

*roughgas:* ({window(p)})

{self.table(lt)}
{self.table(dv)}
The same parameters in smaller boxes (same φ, same settings):

{self.table(st)}
{self.split_and_verdict(n.sp, '8', 'cellulose acetate: theory predicts constant ratio, simulation persistent rotation', v)}"""

    def fig9(self) -> str:
        m = self.mode
        n = evidence.fig9(self.results)
        st, ov, taus = n.st, n.ov, n.taus
        n.spin_k = round(n.spin.f_ref * n.spin_n)
        v = verdicts.fig9(n)
        return f"""
## Figure 9: histogram of ln|ω| and the identity of the fast spinners (cellulose acetate)

*Paper:* "few particles rotate with high angular velocities and dominate the average rotational
energy ... a nearly log normal distribution of the angular velocity"; "Snapshots taken at other
instants of time show that the identity of particles with high rotational velocities is
conserved." (Histogram at τ = 10⁶.)

{self.image('fig9')}

*roughgas:* histograms stored by the workers at τ = {', '.join(f'{t:g}' for t in m.histogram_taus)}
and the angular velocities of every particle at τ = {', '.join(f'{t:g}' for t in taus)} (the
same jobs as figure 8). Persistence: the overlap |A ∩ B|/|A| of the sets A, B of the fastest
spinners (largest |ω|) at two times, for three set sizes, against the k/N that independent sets
would share by chance. The histogram's far tail is a handful of particles spinning about 10³
times faster than the bulk; they hold most of the rotational energy.

{self.table(st)}
{self.table(ov)}
**The fast spinners counted.** The same parameters in DSMC at N = {n.spin_n} (the homogeneous
Boltzmann-Enskog equation: no positions, no clusters, no correlations; right panel of the
figure) and, to tell the spatial correlations from the size of the sample, in DSMC at the
event-driven N, against the event-driven runs, at τ = {', '.join(f'{t:g}' for t in m.spinner_taus)}:
the share of R (the rotational energy of the k fastest spinners over the total) and how many
particles hold half of it (mean ± std over replicas). The fraction {pct(n.spin.f_ref):.3g} %
is the event-driven run's 5 fastest particles; at N = {n.spin_n} it is {n.spin_k} particles.

{self.table(n.spin.tab)}
{self.verdict('9', 'non-Gaussian ω dominated by few fast spinners whose identity persists', v)}"""

    def fig10(self) -> str:
        n = evidence.fig10(self.results)
        pts, pl, lt, dv = n.pts, n.pl, n.lt, n.dv
        v = verdicts.fig10(n)
        return f"""
## Figure 10: roughness floor β ≥ β_min (ε = 0.3, μ = 0.2, β₀ = 0.5)

*Paper:* "The rotational energy shows a plateau for intermediate times and decays asymptotically
like t⁻² for long times. ... The plateau is longer and the decay sets in at later times the
closer β_min is to −1." "β_min = β₀ cancels all μ-dependence of β and thus reveals a constant
β." The paper's theory has no floor; the consistent theory includes it (β = max(β_min, min(β₀,
β*)) averaged over the Gaussian state), so only `consistent` is compared.

{self.image('fig10')}

*roughgas:* ({window(pts[0])})

{self.table(pl)}
{self.table(lt)}
{self.table(dv, 'deviations from the theory at τ = 1, 10, 100, 1000 (click to open)')}
{self.verdict('10', 'β_min: plateau of R, then τ⁻² decay; plateau longer as β_min → −1', v)}"""

    def theories(self) -> str:
        n = evidence.theories(self.results)
        rows, tab, gtab, grid_wins, sx, nw = n.rows, n.tab, n.gtab, n.grid_wins, n.sx, n.nw
        paper_wins = n.paper_wins
        agree4 = self.tables.get("fig4.agreement")
        return f"""
## The two theories

**Where they differ.** The rotational HCS equation of the paper is the Gaussian average of its
collision rule; the translational one (dgl1) is not: in every collision the η²-parts of the
energy changes are m η² g_t² (translational) and m η² g_t²/q (rotational), so the averaged terms
must stand in the ratio q, and as printed they do not. The `consistent` theory replaces the factor
(1 + cos²γ₀ + 2r cos²γ₀)/(1 + r cos²γ₀) in the η₀² term by 1 (r = T_rot/(q T_tr); NOTES.md, item
1). Consequences: `consistent` cools the translational energy faster than `paper` wherever sliding
matters (finite μ, β₀ > −1; the printed η₀² term, a gain, is too large); in f(x) the factor (1 + 2x² cot²γ₀)/(1 + x² cot²γ₀) becomes 1, so
μ₂ = √((1−ε)/(1+ε)) instead of √((1−ε)/(2(1+ε))) and μ₁ moves up as well (figure 5's table: at
ε = 0.9, β₀ = 0.5 μ₁ = {th.mu1(eps=0.9, beta0=0.5):.4f} → {th.mu1(eps=0.9, beta0=0.5, theory='consistent'):.4f},
μ₂ = {th.mu2(eps=0.9):.4f} → {th.mu2(eps=0.9, theory='consistent'):.4f}). The μ → ∞ limit
(constant β₀) and μ = 0 or β₀ = −1 (smooth spheres) are the same in both. Soda-lime glass and
cellulose acetate are rough-phase points of the printed theory and intermediate-phase points of
the consistent one; from R(0) = 0 both predict a constant ratio for them.

**Which one the simulations follow.** Mean |(simulation − theory)/theory| of the replica means
over the decades τ = 1, 10, 100, ... up to the end of the run or τ = {EVIDENCE_TAU_MAX:g}, for
every simulated point at finite μ where both theories apply, including the small boxes of the
finite-size check (N = {min(self.mode.sizes) if self.mode.sizes else 'n/a'}), where the gas stays
homogeneous longest:

{self.table(tab)}
Over these {len(rows)} points the simulation is closer in T to `consistent` at
{nw['early']['consistent']} and to `paper` at {nw['early']['paper']} for τ ≤ {EVIDENCE_TAU_MAX:g},
and at {nw['all']['consistent']} and {nw['all']['paper']} over the whole runs (the rest within
0.5 % of each other: near μ = ∞ or β₀ = −1 the theories coincide, and for ε = 0.97, β₀ = −0.99
they part only after τ ~ 10⁴). Points closer to `paper`: {', '.join(paper_wins) or 'none'}. Over the (ε, μ) grid of figures 4 and 6 (finite μ;
median over μ of |ΔT| at each ε):

{self.table(gtab)}
`consistent` is closer at {grid_wins['consistent']} of the {sum(grid_wins.values())} values of ε,
`paper` at {grid_wins['paper']}. Where ε is small both are far off: there the gas leaves the
homogeneous cooling state within a few tens of collisions per particle (see the finite-size
check below) and then cools more slowly than either theory says, so the theory that cools more
slowly, `paper`, comes out closer by accident; no homogeneous-state theory describes that regime.
For soda-lime glass the replica-mean curve stays within {pct(sx['consistent']['T']):.1f} % (T)
and {pct(sx['consistent']['R']):.1f} % (R) of `consistent` for 1 ≤ τ ≤ 10⁴, while `paper` is up
to {pct(sx['paper']['T']):.1f} % off in T and {pct(sx['paper']['R']):.1f} % in R. On the phase
diagram (figure 4) the measured phases agree with `paper` at
{agree4.rows[0][2] if agree4 else 'n/a'}/{agree4.rows[0][1] if agree4 else 'n/a'} and with
`consistent` at {agree4.rows[1][2] if agree4 else 'n/a'}/{agree4.rows[1][1] if agree4 else 'n/a'}
determined grid points.

**Conclusion.** Where the gas is nearly elastic (ε ≥ 0.9: soda-lime glass, the crossover of
figure 7, the ε ≥ 0.9 rows of the grid) the simulations follow the **consistent** theory within a
few per cent while the printed one is 10–20 % off in T (and, near μ₁ in figure 7, wrong by
orders of magnitude in R at late times); the phase boundaries of the consistent theory also
match the measured phases better (figure 4). At moderate inelasticity (ε ≈ 0.6–0.8) the two
theories bracket the simulations in the first decades of τ (`paper` below, `consistent` above),
and in the small box (N = {min(self.mode.sizes) if self.mode.sizes else 'n/a'}) `consistent` stays
closer later on. For strong inelasticity (ε ≤ 0.5) both theories cool the gas too fast from the
first few collisions per particle on, `paper` somewhat less, at every N we ran; there, and in the
late, non-Gaussian state of cellulose acetate (figures 8 and 9, where both predict a constant
ratio and the simulations keep their rotation), neither homogeneous-cooling theory is adequate.
Overall verdict on the misprint: the correction of NOTES.md item 1 is confirmed by the
simulations in the regime where the HCS approximation itself holds.
"""

    def sizes(self) -> str:
        m = self.mode
        tab = evidence.sizes(self.results)
        if tab is None:
            return ""
        return f"""
## Finite-size check (not in the paper)

The late-time results of the strongly inelastic gases (figures 3, 6, 10 and the small-ε half of
figure 4) depart from both theories in a way that depends on the size of the box. The same
settings as the grid of figures 4 and 6 (to τ = {m.tau['grid']:g}, {m.grid_replicas} replicas)
at N = {', '.join(str(n) for n in m.sizes)} and the grid's N, at the same volume fraction:

{self.table(tab)}
A larger periodic box holds longer-wavelength modes, and the homogeneous cooling state of an
inelastic gas is unstable to them (clustering and vortices), the sooner the smaller ε; once it
breaks up, the collision rate and the velocity distribution are no longer those of the HCS, and
T decays more slowly than Haff's law while R/T drifts. The paper says as much about finite-size
effects in its summary; its figures do not show it. The results at N = 3250 and late times are
therefore a test of the simulation of a large box, not of the HCS theory.
"""

    # -------------------------------------------------------------- assembly
    def build(self) -> str:
        self.header()
        body = [self.fig1(), self.fig2(), self.fig3(), self.fig4(), self.fig5(), self.fig6(),
                self.fig7(), self.fig8(), self.fig9(), self.fig10()]
        theories = self.theories()
        sizes = self.sizes()
        vt = Table("verdicts", ["figure", "the paper's claim", "verdict"])
        for fig, claim, v in self.verdicts:
            vt.add(fig, claim, v)
        self.add("## Verdicts\n\n" + self.table(vt))
        self.add(theories)
        if sizes:
            self.add(sizes)
        for b in body:
            self.add(b)
        self.add("""
## Misprints of the paper that matter here (NOTES.md)

1. The translational HCS equation (dgl1) is not the Gaussian average of the collision rule; the
   `consistent` theory corrects it (figures 2–8, the section on the two theories).
2. In f(x) the symbol is η, not η₀ (figure 5).
3. μ₁ needs the global maximum of g(x), which can sit at x ~ 10³ (figure 7's μ₁ = 0.08717).
4. The small-μ expansion's coefficient is 4, not 8 (section 3.3; not plotted in the paper).
5. "μ₁ → μ₂ as β₀ → 1" should read β₀ → −1 (figure 4's caption).
6. The JKR law's square root is √(2|F_load| F₀ + F₀²) (section 4; cohesion is not in these
   figures).
7. Cellulose acetate is intermediate only under the corrected theory (figure 8).
""")
        text = "\n".join(self.parts)
        # 1e+06 -> 10⁶ in the prose and the tables (numbers stay numbers in tables.json)
        sup = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")
        return re.sub(r"(?<![\d.])1e\+0?(\d+)\b", lambda m: "10" + m.group(1).translate(sup),
                      text)


def generate(db: str, mode: Mode, fig_dir: Path | str, md_path: Path | str) -> dict[str, Any]:
    """Draw every figure and write the report (and tables.json) from the database ``db``."""
    fig_dir, md_path = Path(fig_dir), Path(md_path)
    if not Path(db).exists():
        raise FileNotFoundError(f"no database {db}: run `python -m reproduce.run` first")
    fig_dir.mkdir(parents=True, exist_ok=True)
    md_path.parent.mkdir(parents=True, exist_ok=True)
    store = Store.open(db)
    try:
        for key, fname in figures.FIGURES:
            with np.errstate(all="ignore"):
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    figures.PLOTS[key](store, mode, str(fig_dir / fname))
        rep = Report(store, mode, fig_dir, md_path)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            text = rep.build()
    finally:
        store.close()
    md_path.write_text(text)
    out = {"mode": mode.name, "figures": [f for _, f in figures.FIGURES],
           "verdicts": [{"figure": f, "claim": c, "verdict": v} for f, c, v in rep.verdicts],
           "tables": {k: t.json() for k, t in rep.tables.items()}}
    (fig_dir / "tables.json").write_text(json.dumps(out, indent=1, ensure_ascii=False))
    return out


def locations(quick: bool, out: str | None = None, report: str | None = None,
              db: str | None = None) -> tuple[Path, Path, Path]:
    """The figure folder, the report and the database: those given, else the mode's defaults."""
    fig_dir = Path(out) if out else ROOT / ("docs/reproduction-quick" if quick
                                            else "docs/reproduction")
    md = Path(report) if report else (fig_dir / "REPRODUCTION.md" if quick
                                      else ROOT / "docs/REPRODUCTION.md")
    database = Path(db) if db else ROOT / ("data/reproduction-quick.db" if quick
                                           else "data/reproduction.db")
    return fig_dir, md, database


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m reproduce.report", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="the quick run's database and folder")
    ap.add_argument("--db")
    ap.add_argument("--out", help="figure folder")
    ap.add_argument("--report", help="report path")
    args = ap.parse_args(argv)
    mode = QUICK if args.quick else FULL
    out, md, db = locations(args.quick, args.out, args.report, args.db)
    generate(str(db), mode, out, md)
    print(f"wrote {md} and the figures in {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
