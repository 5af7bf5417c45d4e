"""The figures of Herbst, Huthmann and Zippelius (2000): the sweeps behind each and its plot.

``Mode`` holds the sizes of a run (``FULL``: the paper's N = 3250; ``QUICK``: a smoke test of the
whole pipeline).  ``sweeps(mode)`` lists every sweep to submit as keyword arguments of
``roughgas.Client.submit`` (with a label ``reproduce:<mode>:<figure>`` by which the report finds
it in the database).  The ``plot_*`` functions draw a figure from stored data (``data.Store``)
and the theory, with matplotlib's Agg backend.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from roughgas.analysis import combine, relative_deviation  # noqa: E402
from roughgas.plotting import (BOLTZMANN_LABEL, ENERGY_LABEL, THEORY_STYLES,  # noqa: E402
                               draw_band, draw_residual, draw_theory, finish_residual_axes)
from roughgas_service import theory as th  # noqa: E402
from roughgas_service.storage import Histogram  # noqa: E402

from .data import SHARE_FRACTIONS, Point, Run, Store, SweepData, gauss_share  # noqa: E402

THEORIES = ("paper", "consistent")
SEED = 1
#: the time of the "early" R/T of figure 6: ~20 collisions per particle, before the homogeneous
#: state of the large system breaks up
EARLY_TAU = 100.0
R6_TOP = 20.0
PHI, Q = 0.101, 0.4


@dataclass(frozen=True)
class Mode:
    name: str
    n_particles: int
    replicas: int              # figures 2, 3, 8/9
    grid_replicas: int         # figures 4 and 6 (phase grid)
    curve_replicas: int        # figure 7
    #: figure 10: its late slopes of R scatter by 0.3 between replicas at N = 3250 (clustering),
    #: so a verdict on 4 replicas (a_R < -1.5) turns on the draw; 16 make its error 0.07
    floor_replicas: int
    per_decade: int            # samples per decade of tau (from tau_min = 0.01)
    tau: dict[str, float]      # tau_max per figure
    grid_eps: tuple[float, ...]
    grid_mu: tuple[float, ...]
    ratio_mu: tuple[float, ...]           # figure 6 (mu values simulated)
    crossover_mu: tuple[float, ...]       # figure 7
    beta_mins: tuple[float, ...]          # figure 10
    histogram_taus: tuple[float, ...]     # figure 9
    snapshot_taus: tuple[float, ...]      # figure 9
    #: the DSMC companion of a sweep (key; "grid" also serves "ratio"): (N, replicas)
    dsmc: dict[str, tuple[int, int]] = field(default_factory=dict)
    spinner_taus: tuple[float, ...] = ()  # figure 9: the fast spinners counted (EDMD and DSMC)
    sizes: tuple[int, ...] = ()           # the finite-size check (grid settings, other N)
    size_eps: tuple[float, ...] = (0.3, 0.7, 0.95)
    size_mu: tuple[float, ...] = (0.2, math.inf)
    equilibration: float = 200.0


FULL = Mode(
    name="full", n_particles=3250, replicas=8, grid_replicas=3, curve_replicas=4,
    floor_replicas=16, per_decade=20,
    tau={"fig2": 1e5, "fig3": 1e6, "grid": 1e7, "fig7": 1e9, "fig8": 1e6, "fig10": 1e8},
    grid_eps=(0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95),
    grid_mu=(0.03, 0.1, 0.2, 0.3, 0.45, 0.6, 0.8, 1.2),
    ratio_mu=(0.03, 0.1, 0.2, 0.45, math.inf),
    crossover_mu=(0.0, 0.03, 0.06, 0.08, 0.095, 0.11, 0.13, 0.2, 0.5, math.inf),
    beta_mins=(-1.0, -0.99, -0.95, -0.9, -0.7, -0.5, 0.0, 0.5),
    histogram_taus=(1e4, 1e5, 1e6), snapshot_taus=(1e5, 3e5, 1e6), sizes=(250, 1000),
    dsmc={"fig2": (100_000, 4), "fig3": (100_000, 4), "grid": (20_000, 2), "fig7": (10_000, 2),
          "fig8": (1_000_000, 3)}, spinner_taus=(1e4, 1e5, 1e6))

QUICK = Mode(
    name="quick", n_particles=400, replicas=2, grid_replicas=2, curve_replicas=2,
    floor_replicas=2, per_decade=6,
    tau={"fig2": 1e3, "fig3": 1e3, "grid": 1e3, "fig7": 1e3, "fig8": 1e3, "fig10": 1e4},
    grid_eps=(0.3, 0.7, 0.95), grid_mu=(0.05, 0.2, 0.8), ratio_mu=(0.05, 0.8, math.inf),
    crossover_mu=(0.0, 0.05, 0.2, math.inf), beta_mins=(-1.0, -0.9, 0.5),
    histogram_taus=(1e3,), snapshot_taus=(1e2, 3e2, 1e3), sizes=(250,), size_eps=(0.3, 0.95),
    size_mu=(math.inf,), dsmc={"fig2": (2000, 2), "fig3": (2000, 2), "grid": (1000, 2),
                               "fig7": (1000, 2), "fig8": (10_000, 2)},
    spinner_taus=(1e1, 1e2, 1e3))

MODES = {"full": FULL, "quick": QUICK}

# The paper's parameter points
SODA = dict(eps=0.97, mu=0.092, beta0=0.44)
SMOOTH = dict(eps=0.3, mu=0.2, beta0=0.5)
CELLULOSE = dict(eps=0.87, mu=0.25, beta0=0.43)
CROSS = dict(eps=0.97, beta0=-0.99)
GRID_BETA0 = 0.5


def label(mode: Mode, key: str) -> str:
    return f"reproduce:{mode.name}:{key}"


def samples(tau_max: float, per_decade: int, tau_min: float = 0.01) -> int:
    """Log-spaced samples hitting every decade of tau exactly (1, 10, 100, 1000, ...)."""
    decades = round(math.log10(tau_max / tau_min))
    return per_decade * decades + 1


def common(mode: Mode, tau_key: str, replicas: int) -> dict[str, Any]:
    tau_max = mode.tau[tau_key]
    return dict(n_particles=mode.n_particles, volume_fraction=PHI, q=Q, tau_min=0.01,
                tau_max=tau_max, samples=samples(tau_max, mode.per_decade),
                equilibration=mode.equilibration, replicas=replicas, seed=SEED)


def mu_list(values) -> list:
    return ["inf" if v == math.inf else float(v) for v in values]


def dsmc_companion(mode: Mode, key: str, kw: dict[str, Any]) -> dict[str, Any]:
    """The DSMC sweep beside the EDMD sweep ``kw``: the same points, tau grid and settings, the
    N and replicas of ``mode.dsmc`` (DSMC at N = 10^5 costs about what EDMD at 3250 does per
    collision, docs/DSMC.md); figure 8's snapshots at ``mode.spinner_taus`` only."""
    n, replicas = mode.dsmc[key if key != "ratio" else "grid"]
    out = dict(kw, n_particles=n, replicas=replicas, method=["dsmc"])
    if "snapshot_taus" in out:
        out["snapshot_taus"] = list(mode.spinner_taus)
    return out


def same_n_key(mode: Mode) -> str:
    """The sweep key of figure 8's DSMC run at the event-driven N (figure 9: is a difference
    in the fast spinners spatial, or only the larger N?)."""
    return f"fig8-dsmc-N{mode.n_particles}"


def snapshot_values(plan: dict[str, dict[str, Any]]) -> int:
    """The largest n_particles x len(snapshot_taus) of a plan (the server's cap must allow it)."""
    return max((kw["n_particles"] * len(set(kw.get("snapshot_taus") or ()))
                for kw in plan.values()), default=0)


def sweeps(mode: Mode) -> dict[str, dict[str, Any]]:
    """Sweep key -> keyword arguments of Client.submit (figures 1 and 5 are theory only; the
    phase grid serves figures 4 and 6; the cellulose acetate sweep serves figures 8 and 9)."""
    out: dict[str, dict[str, Any]] = {}
    out["fig2"] = dict(**SODA, **common(mode, "fig2", mode.replicas))
    out["fig3"] = dict(**SMOOTH, **common(mode, "fig3", mode.replicas))
    out["grid"] = dict(eps=list(mode.grid_eps), mu=mu_list(mode.grid_mu), beta0=GRID_BETA0,
                       **common(mode, "grid", mode.grid_replicas))
    extra = [m for m in mode.ratio_mu if m not in mode.grid_mu]
    if extra:  # figure 6's mu values not on the phase grid (same settings: shared jobs dedupe)
        out["ratio"] = dict(eps=list(mode.grid_eps), mu=mu_list(extra), beta0=GRID_BETA0,
                            **common(mode, "grid", mode.grid_replicas))
    out["fig7"] = dict(mu=mu_list(mode.crossover_mu), **CROSS,
                       **common(mode, "fig7", mode.curve_replicas))
    out["fig8"] = dict(**CELLULOSE, **common(mode, "fig8", mode.replicas),
                       histogram_taus=list(mode.histogram_taus), histogram_bins=60,
                       snapshot_taus=sorted(set(mode.snapshot_taus) | set(mode.spinner_taus)))
    out["fig10"] = dict(**SMOOTH, beta_min=list(mode.beta_mins),
                        **common(mode, "fig10", mode.floor_replicas))
    for n in mode.sizes:  # figure 8 at other N (does the rotation persist in small boxes?)
        kw = dict(out["fig8"])
        kw["n_particles"] = n
        out[f"fig8-N{n}"] = kw
    for n in mode.sizes:  # finite-size check: the grid's settings at other N
        kw = dict(eps=list(mode.size_eps), mu=mu_list(mode.size_mu), beta0=GRID_BETA0,
                  **common(mode, "grid", mode.grid_replicas))
        kw["n_particles"] = n
        out[f"size{n}"] = kw
    for key in ("fig2", "fig3", "grid", "ratio", "fig7", "fig8"):
        if key in out and (key if key != "ratio" else "grid") in mode.dsmc:
            out[f"{key}-dsmc"] = dsmc_companion(mode, key, out[key])
    if "fig8-dsmc" in out:  # figure 9's fast spinners in DSMC at the EDMD's N as well
        out[same_n_key(mode)] = dict(out["fig8-dsmc"], n_particles=mode.n_particles,
                                     replicas=mode.replicas)
    for k, kw in out.items():
        kw["label"] = label(mode, k)
    return out


# ============================================================================ helpers
FIGURES: list[tuple[str, str]] = [
    ("fig1", "fig01-beta-of-gamma.png"),
    ("fig2", "fig02-soda-lime-glass.png"),
    ("fig3", "fig03-surviving-rotation.png"),
    ("fig4", "fig04-phase-diagram.png"),
    ("fig5", "fig05-g-of-x.png"),
    ("fig6", "fig06-asymptotic-ratio.png"),
    ("fig7", "fig07-crossover-in-mu.png"),
    ("fig8", "fig08-cellulose-acetate.png"),
    ("fig9", "fig09-histogram-ln-w.png"),
    ("fig10", "fig10-beta-min.png"),
]


def mu_text(mu: float) -> str:
    return "∞" if mu == math.inf else f"{mu:g}"


def _positive(y: np.ndarray) -> np.ndarray:
    y = np.array(y, dtype=float)
    y[~(y > 0)] = np.nan
    return y


def band(ax, point: Point, name: str, color, label: str | None, marker="o", every=None):
    """Replica spread (min..max band) and geometric mean (markers) of one curve, drawn by the
    client's plotting helpers (the same as ``Sweep.plot``)."""
    tau = point.tau
    Y = point.stack(name)
    sel = tau > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        lo, hi = np.nanmin(_positive(Y), axis=0), np.nanmax(_positive(Y), axis=0)
        logs = np.log(_positive(Y))
        gm = np.exp(np.nanmean(logs, axis=0)) if np.isfinite(logs).any() else np.full(tau.shape,
                                                                                      np.nan)
    draw_band(ax, tau, gm, lo, hi, color, label=label, marker=marker,
              every=every or max(1, int(sel.sum() // 40)))


#: the Boltzmann-level (DSMC) curve: a broad translucent line under the simulation's markers and
#: the theories' thin lines (visible where they coincide), in the curve's colour
DSMC_STYLE = {"linestyle": "-", "linewidth": 4.5, "alpha": 0.38, "solid_capstyle": "butt"}
DSMC_LABEL = BOLTZMANN_LABEL  # the client's name of the DSMC curve
DSMC_MARK = "*"


def dsmc_line(ax, point: Point, name: str, color, label: str | None = DSMC_LABEL,
              divide: np.ndarray | None = None) -> bool:
    """The DSMC reference of ``point`` (mean over its DSMC replicas, ``Point.boltzmann``) as a
    broad line with a mean ± 2 SE band (over ``divide`` if given, e.g. Haff's law); False,
    drawing nothing, where no DSMC run is stored."""
    ref = point.boltzmann
    if ref is None:
        return False
    tau = point.tau
    d = np.ones_like(tau) if divide is None else divide
    y, se = ref[name] / d, np.nan_to_num(ref[f"{name}_se"]) / d
    ok = (tau > 0) & np.isfinite(y) & ((y > 0) if ax.get_yscale() == "log" else True)
    lo = np.where(y - 2 * se > 0, y - 2 * se, y) if ax.get_yscale() == "log" else y - 2 * se
    ax.fill_between(tau[ok], lo[ok], (y + 2 * se)[ok], color=color, alpha=0.15, lw=0,
                    zorder=1.2)
    ax.plot(tau[ok], y[ok], color=color, label=label, zorder=1.5, **DSMC_STYLE)
    return True


def theory_lines(ax, point: Point, name: str, color, label_prefix: str | None = "",
                 theories=THEORIES):
    """Each theory's curve of ``name`` in its line style (client's THEORY_STYLES), in
    ``color``, above the simulation."""
    for t in theories:
        c = point.theory.get(t, {})
        if "error" in c:
            continue
        lab = None if label_prefix is None else f"{label_prefix}{t} theory"
        draw_theory(ax, point.tau, c[name], t, label=lab, color=color)


def finish(fig, path: str, title: str | None = None, bottom: float = 0.0) -> None:
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, bottom, 1, 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def loglog_axes(ax, xlabel=r"$\tau$", ylabel="energy"):
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, which="major", alpha=0.3)


def _need(sd: SweepData | None, key: str) -> SweepData:
    if sd is None or not sd.points:
        raise LookupError(f"no stored results for {key}: run `python -m reproduce.run` first")
    return sd


# ============================================================================ the figures
def plot_fig1(store: Store, mode: Mode, path: str) -> None:
    """beta(gamma) for several mu; eps = 0.5, beta0 = 0.5 (theory: the collision rule)."""
    gamma = np.linspace(math.pi / 2, math.pi, 600)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    mus = [0.0, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, math.inf]
    cmap = plt.get_cmap("viridis")
    for i, mu in enumerate(mus):
        b = th.beta(gamma, eps=0.5, mu=mu, beta0=0.5)
        ax.plot(gamma / math.pi, b, color=cmap(i / (len(mus) - 1)), label=rf"$\mu$ = {mu_text(mu)}")
    ax.set_xlabel(r"impact angle $\gamma/\pi$")
    ax.set_ylabel(r"tangential restitution $\beta(\gamma)$")
    ax.set_ylim(-1.05, 0.6)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    finish(fig, path, r"Fig. 1: $\beta(\gamma)$, $\epsilon$ = 0.5, $\beta_0$ = 0.5")


def _energy_figure(point: Point, path: str, title: str, n: int) -> None:
    fig, (ax, rx) = plt.subplots(2, 1, figsize=(6.5, 7), sharex=True,
                                 gridspec_kw={"height_ratios": [3, 1.4]})
    band(ax, point, "T", "C0", f"simulation T ({n} replicas, range and mean)")
    band(ax, point, "R", "C3", "simulation R", marker="s")
    theory_lines(ax, point, "T", "C0", "T: ")
    theory_lines(ax, point, "R", "C3", "R: ")
    ref = point.boltzmann
    spread = "mean ± 2 SE" if ref and ref["replicas"] > 1 else "one replica: no SE band"
    dsmc_n = f", N = {point.dsmc.params['n_particles']}, {spread}" if ref else ""
    dsmc_line(ax, point, "T", "C0", f"T: {DSMC_LABEL}{dsmc_n}")
    dsmc_line(ax, point, "R", "C3", f"R: {DSMC_LABEL}")
    loglog_axes(ax, ylabel=ENERGY_LABEL)
    ax.set_xlabel("")
    tau = point.tau[point.tau > 0]
    ax.set_xlim(tau.min(), tau.max())
    ymin = np.nanmin(_positive(np.concatenate([point.stack("T").ravel(),
                                               point.stack("R").ravel()])))
    ax.set_ylim(max(ymin / 3, 1e-14), 2.0)
    ax.legend(fontsize=7.5, loc="lower left")
    for name, color in (("T", "C0"), ("R", "C3")):
        for t in THEORIES:
            c = point.theory.get(t, {})
            if "error" in c:
                continue
            # per replica simulation/theory - 1, its mean over the range of the replicas
            # (shaded for the consistent theory)
            d = combine(relative_deviation(point.stack(name), c[name]))
            draw_residual(rx, point.tau, d, color, label=f"{name} vs {t}", scale=100.0,
                          band="range" if t == "consistent" else None,
                          linestyle=THEORY_STYLES[t]["linestyle"])
        c = point.theory.get("consistent", {})
        if ref is not None and "error" not in c:  # the closure part: DSMC / consistent - 1
            closure = relative_deviation(ref[name], c[name])
            sel = (point.tau > 0) & np.isfinite(closure)
            rx.plot(point.tau[sel], 100 * closure[sel], color=color, zorder=1.5,
                    label=f"{name}: {DSMC_LABEL} vs consistent", **DSMC_STYLE)
    finish_residual_axes(rx, "consistent", percent=True, xlabel=r"$\tau$")
    rx.set_ylabel("simulation / theory − 1 (%)")
    lim = 30.0
    rx.set_ylim(-lim, lim)
    rx.legend(fontsize=7, ncol=2, loc="lower left")
    finish(fig, path, title)


def _one_point_figure(store: Store, mode: Mode, path: str, key: str, title: str) -> None:
    p = _need(store.sweep(label(mode, key)), key).points[0]
    _energy_figure(p, path, f"{title}, N = {p.params['n_particles']}", p.n)


def plot_fig2(store: Store, mode: Mode, path: str) -> None:
    _one_point_figure(store, mode, path, "fig2", r"Fig. 2: soda-lime glass ($\epsilon$ = 0.97, "
                      r"$\mu$ = 0.092, $\beta_0$ = 0.44)")


def plot_fig3(store: Store, mode: Mode, path: str) -> None:
    _one_point_figure(store, mode, path, "fig3", r"Fig. 3: rotation survives ($\epsilon$ = 0.3, "
                      r"$\mu$ = 0.2, $\beta_0$ = 0.5)")


def plot_fig8(store: Store, mode: Mode, path: str) -> None:
    _one_point_figure(store, mode, path, "fig8", r"Fig. 8: cellulose acetate ($\epsilon$ = 0.87, "
                      r"$\mu$ = 0.25, $\beta_0$ = 0.43)")


def grid_points(store: Store, mode: Mode) -> list[Point]:
    pts = list(_need(store.sweep(label(mode, "grid")), "grid").points)
    extra = store.sweep(label(mode, "ratio"))
    if extra is not None:
        pts += extra.points
    return pts


PHASE_MARK = {"constant_ratio": ("o", "C0", "simulation: constant R/T (rough)"),
              "surviving_rotation": ("s", "C3", "simulation: rotation survives (smooth)"),
              "undetermined": ("x", "0.4", "simulation: undetermined")}


def plot_fig4(store: Store, mode: Mode, path: str) -> None:
    fig, ax = plt.subplots(figsize=(9, 5))
    eps = np.linspace(0.005, 0.995, 100)
    for t, color in (("paper", "k"), ("consistent", "C2")):
        pd = th.phase_diagram(beta0=GRID_BETA0, eps=eps, theory=t)
        ax.plot(pd.eps, pd.mu1, color=color, ls="-", label=rf"$\mu_1(\epsilon)$, {t} theory")
        ax.plot(pd.eps, pd.mu2, color=color, ls="--", label=rf"$\mu_2(\epsilon)$, {t} theory")
    seen = set()
    for p in grid_points(store, mode):
        if p.mu == math.inf:
            continue
        m = p.majority()
        mk, c, lab = PHASE_MARK[m]
        ax.plot(p.eps, p.mu, mk, color=c, mfc="none" if m != "undetermined" else c, ms=8,
                mew=1.5, label=None if m in seen else lab)
        seen.add(m)
        if p.dsmc is not None:
            dm = p.dsmc.majority()
            _, dc, dlab = PHASE_MARK[dm]
            ax.plot(p.eps, p.mu, ".", color=dc, ms=6, label=None if ("d", dm) in seen else
                    f"{DSMC_LABEL}: " + dlab.split(": ", 1)[1])
            seen.add(("d", dm))
    ax.set_xlabel(r"normal restitution $\epsilon$")
    ax.set_ylabel(r"Coulomb friction $\mu$")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, max(1.0, max(mode.grid_mu) * 1.05))
    ax.text(0.02, 0.01, "smooth", fontsize=11, color="C3")
    ax.text(0.85, 0.9 * ax.get_ylim()[1], "rough", fontsize=11, color="C0")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    ax.grid(alpha=0.3)
    finish(fig, path, rf"Fig. 4: phase diagram, $\beta_0$ = 0.5, R(0) = 0 "
                      rf"(markers: majority of replicas, $\tau \leq$ {mode.tau['grid']:g})")


def plot_fig5(store: Store, mode: Mode, path: str) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True)
    x = 1.0 + np.logspace(-3, 3.5, 800)
    for ax, t in zip(axes, THEORIES):
        m1 = th.mu1(eps=0.9, beta0=0.5, theory=t)
        m2 = th.mu2(eps=0.9, theory=t)
        mus = [(0.05, None), (m1, r"$\mu_1$"), (0.5 * (m1 + m2), None), (m2, r"$\mu_2$"),
               (0.3, None), (math.inf, None)]
        cmap = plt.get_cmap("plasma")
        for i, (mu, name) in enumerate(mus):
            y = th.g(x, eps=0.9, mu=mu, beta0=0.5, theory=t)
            lab = rf"$\mu$ = {mu_text(mu) if name is None else f'{mu:.5f}'}" if (
                name or mu in (0.05, 0.3, math.inf)) else rf"$\mu$ = {mu:.4f}"
            lab += (
                f" = {name}" if name else "")
            ax.plot(x, y, color=cmap(i / len(mus)), label=lab)
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xscale("log")
        ax.set_xlabel(r"$x = \sqrt{1 + k/q}$  (k = R/T)")
        ax.set_title(f"{t} theory: $\\mu_1$ = {m1:.5f}, $\\mu_2$ = {m2:.5f}", fontsize=9)
        ax.set_ylim(-0.6, 0.6)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    axes[0].set_ylabel(r"$g(x) = x f(x)$")
    finish(fig, path, r"Fig. 5: g(x), $\epsilon$ = 0.9, $\beta_0$ = 0.5")


def plot_fig6(store: Store, mode: Mode, path: str) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(11, 5.6), sharey=True)
    eps = np.linspace(0.0, 0.995, 120)
    pts = grid_points(store, mode)
    cmap = plt.get_cmap("viridis")
    mus = list(mode.ratio_mu)
    for ax, t in zip(axes, THEORIES):
        for i, mu in enumerate(mus):
            color = cmap(i / max(1, len(mus) - 1))
            k = [th.asymptote(eps=e, mu=mu, beta0=GRID_BETA0, theory=t).ratio for e in eps]
            k = np.array([np.nan if v is None else v for v in k])
            ax.plot(eps, k, color=color, label=rf"theory, $\mu$ = {mu_text(mu)}")
            sel = [p for p in pts if p.mu == mu]
            for p in sorted(sel, key=lambda p: p.eps):
                for r, filled, dx in ((p.ratio_at(EARLY_TAU), True, -0.006),
                                      (p.late_ratio(), False, 0.006)):
                    r = r[np.isfinite(r) & (r > 0)]
                    if not r.size:
                        continue
                    gm = float(np.exp(np.mean(np.log(r))))
                    if not filled and p.majority() == "surviving_rotation":
                        # R/T still growing: marked at the top edge, value in the report
                        ax.plot(p.eps + dx, R6_TOP * 0.7, "^", color=color, mfc="none", ms=6)
                        continue
                    ax.errorbar(p.eps + dx, gm, yerr=[[gm - r.min()], [r.max() - gm]],
                                fmt="o", color=color, mfc=color if filled else "none", ms=4.5,
                                capsize=2, lw=0.8)
                d = p.dsmc
                if d is not None and d.majority() != "surviving_rotation":
                    r = d.late_ratio()
                    r = r[np.isfinite(r) & (r > 0)]
                    if r.size:
                        ax.plot(p.eps + 0.018, float(np.exp(np.mean(np.log(r)))), DSMC_MARK,
                                color=color, ms=8, mec="k", mew=0.4, zorder=4)
        ax.set_yscale("log")
        ax.set_xlabel(r"$\epsilon$")
        ax.set_title(f"lines: {t} theory", fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(r"asymptotic $R/T$")
    axes[0].plot([], [], "ko", label=rf"simulation, R/T at $\tau$ = {EARLY_TAU:g} (range over "
                 "replicas)")
    axes[0].plot([], [], "ko", mfc="none", label="simulation, R/T over the last decade")
    axes[0].plot([], [], "k^", mfc="none", label="simulation, last decade, rotation survives "
                 "(R/T still growing, off scale)")
    axes[0].plot([], [], DSMC_MARK, color="0.5", mec="k", mew=0.4, ms=8,
                 label=f"{DSMC_LABEL}, R/T over the last decade")
    for ax in axes:
        ax.set_ylim(1e-2, R6_TOP)
    fig.legend(*axes[0].get_legend_handles_labels(), fontsize=7.5, loc="lower center", ncol=3)
    finish(fig, path, rf"Fig. 6: asymptotic R/T against $\epsilon$, $\beta_0$ = 0.5 "
                      rf"(simulation to $\tau$ = {mode.tau['grid']:g}, N = "
                      rf"{pts[0].params['n_particles']})", bottom=0.17)


def plot_fig7(store: Store, mode: Mode, path: str) -> None:
    sd = _need(store.sweep(label(mode, "fig7")), "fig7")
    fig, axes = plt.subplots(1, 3, figsize=(17, 5.2))
    pts = sorted(sd.points, key=lambda p: p.mu)
    cmap = plt.get_cmap("turbo")
    eps = CROSS["eps"]
    for i, p in enumerate(pts):
        color = cmap(0.05 + 0.9 * i / max(1, len(pts) - 1))
        for ax, name in ((axes[0], "T"), (axes[2], "R")):
            if not np.any(p.stack(name) > 0):
                continue
            band(ax, p, name, color, rf"$\mu$ = {mu_text(p.mu)}", every=None)
            theory_lines(ax, p, name, color, None)
            dsmc_line(ax, p, name, color, None)
        # T relative to smooth spheres (Haff's law with the same eps)
        sel = p.tau > 0
        haff = (1.0 + (1.0 - eps ** 2) * p.tau / 8.0) ** -2
        Y = p.stack("T") / haff
        every = max(1, int(sel.sum() // 40))
        idx = np.flatnonzero(sel)[::every]
        axes[1].fill_between(p.tau[sel], Y.min(axis=0)[sel], Y.max(axis=0)[sel], color=color,
                             alpha=0.25, lw=0)
        axes[1].plot(p.tau[idx], np.exp(np.log(Y).mean(axis=0))[idx], "o", color=color, ms=3.5,
                     mfc="none", label=rf"$\mu$ = {mu_text(p.mu)}")
        for t in THEORIES:
            c = p.theory.get(t, {})
            if "error" not in c:
                draw_theory(axes[1], p.tau, c["T"] / haff, t, color=color)
        dsmc_line(axes[1], p, "T", color, None, divide=haff)
    m1p = th.mu1(eps=0.97, beta0=-0.99, theory="paper")
    m1c = th.mu1(eps=0.97, beta0=-0.99, theory="consistent")
    for ax, name in zip(axes, ("T", r"$T / T_{smooth}$", "R")):
        loglog_axes(ax, ylabel=name)
        ax.plot([], [], "k--", label="paper theory")
        ax.plot([], [], "k-", label="consistent theory")
        if pts[0].boltzmann is not None:
            ax.plot([], [], color="0.3", label=f"{DSMC_LABEL}, N = "
                    f"{pts[0].dsmc.params['n_particles']}", **DSMC_STYLE)
    axes[1].set_yscale("linear")
    axes[1].legend(fontsize=7, loc="upper left", ncol=2)
    axes[0].set_title("translational energy T", fontsize=9)
    axes[1].set_title(r"T relative to smooth spheres, $T_{smooth} = (1 + (1-\epsilon^2)\tau/8)^{-2}$",
                      fontsize=9)
    axes[2].set_title(r"rotational energy R ($\mu$ = 0: R = 0 exactly, not shown)", fontsize=9)
    axes[2].legend(fontsize=7, loc="lower left", ncol=2)
    finish(fig, path, rf"Fig. 7: crossover in $\mu$, $\epsilon$ = 0.97, $\beta_0$ = -0.99; "
                      rf"$\mu_1$ = {m1p:.5f} (paper), {m1c:.5f} (consistent); N = "
                      rf"{pts[0].params['n_particles']}")


def fast_set(w: np.ndarray, frac: float = 0.05, k: int | None = None) -> set[int]:
    """Indices of the fastest-spinning particles: the top ``frac`` (or the top ``k``) in |w|."""
    mag = np.linalg.norm(w, axis=1)
    k = k if k is not None else max(1, int(round(frac * len(mag))))
    return set(np.argsort(mag)[-k:].tolist())


#: the sets whose persistence figure 9 measures: (name, fraction of N or None, fixed count)
FAST_SETS = (("top 5 %", 0.05, None), ("top 1 %", 0.01, None), ("5 fastest", None, 5))


def overlaps(runs, taus) -> dict[str, dict[tuple[float, float], list[float]]]:
    """Per set definition and pair of snapshot times: the overlap |A & B| / |A| per replica."""
    pairs = [(a, b) for i, a in enumerate(taus) for b in taus[i + 1:]]
    out: dict[str, dict[tuple[float, float], list[float]]] = {n: {pr: [] for pr in pairs}
                                                              for n, _, _ in FAST_SETS}
    for r in runs:
        ss = {round(s.tau, 6): s for s in r.snapshots()}
        for a, b in pairs:
            sa, sb = ss.get(round(a, 6)), ss.get(round(b, 6))
            if sa is None or sb is None:
                continue
            for name, frac, k in FAST_SETS:
                A, B = fast_set(sa.w, frac or 0.0, k), fast_set(sb.w, frac or 0.0, k)
                out[name][(a, b)].append(len(A & B) / len(A))
    return out


def lnw_histogram(run: Run, tau: float) -> Histogram | None:
    """The run's stored histogram of ln|w| at ``tau``, or None."""
    return next((h for h in run.histograms() if h.quantity == "ln_w"
                 and math.isclose(h.tau, tau)), None)


def lnw_stairs(ax, point: Point, tau: float, n: int, label: str, **style) -> list[Histogram]:
    """Each replica's histogram of ln|w| at ``tau`` as stairs in ``style``, in particles per
    unit of ln|w| (bins differ by replica) scaled from the point's N to ``n``, empty bins
    left out, ``label`` on the first; the histograms drawn."""
    hs = [h for r in point.runs if (h := lnw_histogram(r, tau)) is not None]
    n_point = int(point.params["n_particles"])
    for i, h in enumerate(hs):
        dens = h.counts / np.diff(h.edges)
        if n_point != n:
            dens = dens * n / n_point
        ax.stairs(np.where(h.counts > 0, dens, np.nan), h.edges, label=label if i == 0 else None,
                  **style)
    return hs


def plot_fig9(store: Store, mode: Mode, path: str) -> None:
    sd = _need(store.sweep(label(mode, "fig8")), "fig8")
    p = sd.points[0]
    n = int(p.params["n_particles"])
    tau_h = max(mode.histogram_taus)
    fig, axes = plt.subplots(1, 3, figsize=(18, 5.2))
    ax = axes[0]
    d = p.dsmc
    if d is not None:
        lnw_stairs(ax, d, tau_h, n, color="C2", lw=3, alpha=0.45,
                   label=f"{DSMC_LABEL}, N = {d.params['n_particles']}, scaled to N = {n}")
    hs = lnw_stairs(ax, p, tau_h, n, color="C0", alpha=0.6, lw=0.9,
                    label="simulation (each replica)")
    snaps = [s for r in p.runs for s in r.snapshots() if math.isclose(s.tau, tau_h)]
    if snaps and hs:
        lnw = np.linspace(min(h.edges[0] for h in hs) - 1, max(h.edges[-1] for h in hs) + 1,
                          500)
        wv = np.exp(lnw)
        for w2, style, lab in (
                (np.mean([np.mean(np.sum(s.w ** 2, axis=1)) for s in snaps]), "k--",
                 r"Gaussian $\omega$ with the same $\langle\omega^2\rangle$"),
                (np.mean([np.mean(np.sort(np.sum(s.w ** 2, axis=1))[:-5]) for s in snaps]),
                 "k:", r"Gaussian $\omega$ with the $\langle\omega^2\rangle$ of all but the 5 "
                 "fastest")):
            sigma = math.sqrt(w2 / 3.0)
            # expected counts per bin of ln|w| for a Maxwellian |w|: N |w| f(|w|) d ln|w|
            f = math.sqrt(2 / math.pi) * wv ** 3 / sigma ** 3 * np.exp(-wv ** 2 / (2 * sigma ** 2))
            ax.plot(lnw, n * f, style, lw=1, label=lab)
    ax.set_yscale("log")
    ax.set_ylim(1.0, 3 * n)
    ax.set_xlabel(r"$\ln |\omega|$")
    ax.set_ylabel(r"particles per unit of $\ln|\omega|$")
    ax.set_title(rf"histogram of ln|$\omega$| at $\tau$ = {tau_h:g} ({len(p.runs)} replicas)",
                 fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(alpha=0.3)
    ax = axes[1]
    taus = sorted(mode.snapshot_taus)
    ov = overlaps(p.runs, taus)
    pairs = list(next(iter(ov.values())).keys())
    for c, (name, frac, k) in enumerate(FAST_SETS):
        kk = k if k is not None else max(1, int(round(frac * n)))
        means = [np.mean(ov[name][pr]) if ov[name][pr] else np.nan for pr in pairs]
        lo = [np.min(ov[name][pr]) if ov[name][pr] else np.nan for pr in pairs]
        hi = [np.max(ov[name][pr]) if ov[name][pr] else np.nan for pr in pairs]
        x = np.arange(len(pairs)) + (c - 1) * 0.08
        ax.errorbar(x, means, yerr=[np.subtract(means, lo), np.subtract(hi, means)], fmt="o-",
                    color=f"C{c}", capsize=3, label=f"{name} |ω| (replica mean, range)")
        ax.axhline(kk / n, color=f"C{c}", ls="--", lw=0.9)
    ax.plot([], [], "k--", lw=0.9, label="chance (k/N), same colours")
    ax.set_xticks(range(len(pairs)))
    ax.set_xticklabels([f"{a:g} → {b:g}" for a, b in pairs], fontsize=8)
    ax.set_xlabel(r"pair of snapshot times $\tau$")
    ax.set_ylabel("overlap of the sets of fastest spinners")
    ax.set_ylim(0, 1.05)
    ax.set_title("do the fast spinners stay the same particles?", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    share_panel(axes[2], p, mode)
    finish(fig, path, rf"Fig. 9: cellulose acetate ($\epsilon$ = 0.87, $\mu$ = 0.25, "
                      rf"$\beta_0$ = 0.43), N = {n}")


def share_panel(ax, p: Point, mode: Mode) -> None:
    """Figure 9, right: the share of R held by the fastest fraction f of the particles, EDMD
    (markers, replica mean) and DSMC (broad lines) at each of ``mode.spinner_taus``."""
    taus = sorted(mode.spinner_taus)
    for i, t in enumerate(taus):
        color = ("C0", "C3", "C2", "C1")[i % 4]
        for q, dsmc in ((p, False), (p.dsmc, True)):
            counts = q.spinners([t])[t] if q is not None else []
            if not counts:
                continue
            y = np.nanmean([c["curve"] for c in counts], axis=0)
            nn = int(q.params["n_particles"])
            if dsmc:
                ax.plot(SHARE_FRACTIONS, y, color=color, label=rf"{DSMC_LABEL}, N = {nn}, "
                        rf"$\tau$ = {t:g}", **DSMC_STYLE)
            else:
                ax.plot(SHARE_FRACTIONS, y, "o", color=color, mfc="none", ms=4,
                        label=rf"simulation, N = {nn}, $\tau$ = {t:g}")
    f = SHARE_FRACTIONS
    ax.plot(f, [gauss_share(x) for x in f], "k:", lw=1, label=r"Gaussian $\omega$")
    ax.axhline(0.5, color="0.5", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("fraction f of the particles (the fastest spinners)")
    ax.set_ylabel("their share of the rotational energy R")
    ax.set_ylim(0, 1.02)
    ax.set_title("how few particles hold the rotational energy?", fontsize=9)
    ax.legend(fontsize=6.5, loc="upper left")
    ax.grid(alpha=0.3)


def plot_fig10(store: Store, mode: Mode, path: str) -> None:
    sd = _need(store.sweep(label(mode, "fig10")), "fig10")
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    pts = sorted(sd.points, key=lambda p: p.beta_min)
    cmap = plt.get_cmap("viridis")
    for i, p in enumerate(pts):
        color = cmap(i / max(1, len(pts) - 1))
        lab = rf"$\beta_{{min}}$ = {p.beta_min:g}"
        band(axes[1], p, "R", color, lab)
        theory_lines(axes[1], p, "R", color, None, theories=("consistent",))
        band(axes[0], p, "T", color, lab)
        theory_lines(axes[0], p, "T", color, None, theories=("consistent",))
    tau = pts[0].tau[pts[0].tau > 0]
    ref = tau[tau >= 1e3]
    for ax, name in zip(axes, ("T", "R")):
        loglog_axes(ax, ylabel=name)
        ax.plot([], [], "k-", label="consistent theory (with the floor)")
        if ref.size:
            y0 = 1e-2 if name == "R" else 1e-4
            ax.plot(ref, y0 * (ref / ref[0]) ** -2.0, "k:", lw=1, label=r"$\propto \tau^{-2}$")
        ax.legend(fontsize=7, loc="lower left", ncol=2)
    axes[0].set_title("translational energy T", fontsize=9)
    axes[1].set_title("rotational energy R: plateau, then Haff decay", fontsize=9)
    finish(fig, path, r"Fig. 10: roughness floor $\beta \geq \beta_{min}$, $\epsilon$ = 0.3, "
                      r"$\mu$ = 0.2, $\beta_0$ = 0.5 (the paper's theory has no floor)")


PLOTS: dict[str, Callable[[Store, Mode, str], None]] = {
    "fig1": plot_fig1, "fig2": plot_fig2, "fig3": plot_fig3, "fig4": plot_fig4,
    "fig5": plot_fig5, "fig6": plot_fig6, "fig7": plot_fig7, "fig8": plot_fig8,
    "fig9": plot_fig9, "fig10": plot_fig10,
}
