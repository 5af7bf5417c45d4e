"""Plots of simulations against the HCS theory: one job (:func:`plot_result`) or every point of
a sweep with its replicas combined (:func:`plot_sweep`), and the drawing helpers they share with
the reproduction of the paper's figures (``reproduce/figures.py``).

The style, in every plot:

* the simulation in the colour of its quantity (T blue, R red): the replica mean as open markers
  over a shaded band (mean -+ standard error by default, or the range of the replicas);
* the theories as lines in their own colour *and* line style (consistent: black, solid; paper:
  orange, dashed), drawn above the bands and the markers (``zorder``), so no marker hides them;
* a residual panel under the curves: simulation/theory - 1 of T and R with its band, against
  one theory (``theory="consistent"`` by default, ``theory="paper"`` one argument away), and a
  zero line;
* where the job (or point) has a Boltzmann-level reference (DSMC, ``Result.boltzmann``): its T
  and R as dotted purple lines over their standard-error band ("Boltzmann (DSMC)"), and in the
  residual panel DSMC/theory - 1 (the closure part, dotted, in the quantity's colour) beside
  simulation/theory - 1, with the server's split at the end written out: the gap between the
  two lines is the spatial part, 1 + total = (1 + closure)(1 + spatial);
* log-log curves; axes labelled with what tau, T and R are.

matplotlib is optional (``pip install 'roughgas[plot]'``).  Without an Axes or a path the
figures are made through pyplot (notebooks show them); with ``path=`` (and :func:`save_plot`)
pyplot is never touched: an Agg canvas works without a display.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from .analysis import DEFAULT_THEORY, THEORIES, Band, BoltzmannCurve, Point, relative_deviation

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from .sweep import Result

__all__ = ["plot_result", "plot_sweep", "save_plot", "draw_band", "draw_theory",
           "draw_residual", "draw_boltzmann", "draw_closure", "split_text",
           "finish_residual_axes", "limit_residuals", "label_curve_axes", "COLORS",
           "THEORY_STYLES", "BOLTZMANN_STYLE", "BOLTZMANN_LABEL", "TAU_LABEL", "ENERGY_LABEL"]

COLORS = {"T": "#1f4e9c", "R": "#c0392b"}
MARKERS = {"T": "o", "R": "s"}
#: the theories' own colour and line style (the default theory solid)
THEORY_STYLES: dict[str, dict[str, Any]] = {
    "consistent": {"color": "black", "linestyle": "-", "linewidth": 1.4},
    "paper": {"color": "#e67e00", "linestyle": (0, (5, 2.5)), "linewidth": 1.6},
}
#: the Boltzmann-level (DSMC) reference: its own colour and a dotted line (the dashboard's)
BOLTZMANN_STYLE: dict[str, Any] = {"color": "#7b3294", "linestyle": (0, (1, 1.5)),
                                   "linewidth": 2.0}
BOLTZMANN_LABEL = "Boltzmann (DSMC)"
TAU_LABEL = r"reduced time $\tau$ (collisions per particle scale)"
ENERGY_LABEL = r"$T = T_{tr}/T_{tr}(0)$,  $R = T_{rot}/T_{tr}(0)$"
BAND_TEXT = {"se": "mean ± SE", "2se": "mean ± 2 SE", "range": "mean, range"}
Z_BAND, Z_MARKERS, Z_THEORY = 1.0, 2.0, 3.0
#: from about one collision per particle on, the homogeneous cooling state holds
HCS_START = 1.0


def _need_matplotlib() -> Any:
    try:
        import matplotlib
    except ImportError as exc:
        raise ImportError("plotting needs matplotlib: pip install 'roughgas[plot]'") from exc
    return matplotlib


def _fmt(v: Any) -> str:
    """A parameter for a LaTeX title: numbers as %g ("inf" as the infinity sign)."""
    return f"{v:g}".replace("inf", r"\infty") if isinstance(v, (int, float)) else str(v)


def point_title(params: dict[str, Any]) -> str:
    parts = [rf"$\varepsilon={_fmt(params.get('eps'))}$", rf"$\mu={_fmt(params.get('mu'))}$",
             rf"$\beta_0={_fmt(params.get('beta0'))}$"]
    for key, tex, neutral in (("beta_min", r"\beta_{min}", -1.0), ("cohesion", "c", 0.0)):
        if key in params and params[key] != neutral:
            parts.append(rf"${tex}={_fmt(params[key])}$")
    if params.get("method") == "dsmc":
        parts.append("DSMC")
    return ", ".join(parts)


def default_title(result: "Result") -> str:
    p = result.params
    title = point_title(p)
    if "n_particles" in p:
        title += f", N={p['n_particles']}"
    return f"job {result.id}: {title}"


# ------------------------------------------------------------------------- drawing helpers
def _on_log(tau: np.ndarray, y: np.ndarray | None = None) -> np.ndarray:
    """The samples a log axis can show: tau > 0 (and y > 0, finite)."""
    ok = np.asarray(tau) > 0
    if y is not None:
        y = np.asarray(y, dtype=float)
        ok &= np.isfinite(y) & (y > 0)
    return ok


def draw_band(ax: "Axes", tau: np.ndarray, center: np.ndarray, lo: np.ndarray | None,
              hi: np.ndarray | None, color: Any, label: str | None = None,
              marker: str = "o", every: int | None = None, markersize: float = 3.5,
              line: Mapping[str, Any] | None = None, alpha: float = 0.22) -> None:
    """The simulation: a shaded band lo..hi (skipped when None; where lo or hi is NaN, none)
    and open markers at ``center`` (every ``every``-th sample; default: about 30 markers),
    below the theories; with ``line`` (a line style, e.g. BOLTZMANN_STYLE), ``center`` as that
    line through every sample instead, just below the theories."""
    tau, center = np.asarray(tau, dtype=float), np.asarray(center, dtype=float)
    if lo is not None and hi is not None:
        lo_, hi_ = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        sel = _on_log(tau) & np.isfinite(lo_) & np.isfinite(hi_)
        if ax.get_yscale() == "log":
            floor = np.where(center > 0, center, np.inf)
            lo_ = np.where(lo_ > 0, lo_, np.minimum(floor, hi_) / 10.0)
        if sel.any():
            ax.fill_between(tau[sel], lo_[sel], hi_[sel], color=color, alpha=alpha,
                            linewidth=0, zorder=Z_BAND)
    shown = np.flatnonzero(_on_log(tau, center) if ax.get_yscale() == "log" else
                           _on_log(tau) & np.isfinite(center))
    if line is not None:
        ax.plot(tau[shown], center[shown], label=label, zorder=Z_THEORY - 0.5, **line)
        return
    step = every or max(1, int(math.ceil(shown.size / 30)))
    idx = shown[::step]
    ax.plot(tau[idx], center[idx], linestyle="none", marker=marker, markersize=markersize,
            markerfacecolor="none", markeredgecolor=color, markeredgewidth=0.9, label=label,
            zorder=Z_MARKERS)


def draw_theory(ax: "Axes", tau: np.ndarray, y: np.ndarray, theory: str,
                label: str | None = None, color: Any = None) -> None:
    """A theory's curve in its own style (THEORY_STYLES; ``color`` overrides the colour, e.g.
    one per parameter point), above the simulation's bands and markers."""
    tau, y = np.asarray(tau, dtype=float), np.asarray(y, dtype=float)
    ok = _on_log(tau, y) if ax.get_yscale() == "log" else _on_log(tau) & np.isfinite(y)
    style = dict(THEORY_STYLES.get(theory, {"linestyle": ":"}))
    if color is not None:
        style["color"] = color
    ax.plot(tau[ok], y[ok], label=label, zorder=Z_THEORY, **style)


def draw_residual(ax: "Axes", tau: np.ndarray, deviation: Band, color: Any,
                  label: str | None = None, band: str | None = "se", scale: float = 1.0,
                  linestyle: Any = "-") -> None:
    """simulation/theory - 1 (times ``scale``, e.g. 100 for percent): the mean as a line over
    its band (``band``: "se", "2se", "range", or None for the line alone); tau <= 0 is left
    out (log time axis)."""
    tau = np.asarray(tau, dtype=float)
    sel = _on_log(tau) & np.isfinite(deviation.mean)
    if band is not None:
        lo, hi = deviation.interval(band)
        edges = sel & np.isfinite(lo) & np.isfinite(hi)
        ax.fill_between(tau[edges], scale * lo[edges], scale * hi[edges], color=color,
                        alpha=0.22, linewidth=0, zorder=Z_BAND)
    ax.plot(tau[sel], scale * deviation.mean[sel], color=color, linestyle=linestyle,
            linewidth=1.2, label=label, zorder=Z_MARKERS)


def draw_boltzmann(ax: "Axes", ref: BoltzmannCurve, label: str | None = BOLTZMANN_LABEL
                   ) -> None:
    """The DSMC reference's T and R as lines in BOLTZMANN_STYLE where they are positive, over
    their mean -+ standard error band where it stays above 0 (none with one DSMC run), between
    the simulation's markers and the theories, on any axis (``draw_band`` with a line)."""
    for q in ("T", "R"):
        band = ref.band(q)
        lo, hi = band.interval("se")
        with np.errstate(invalid="ignore"):  # NaN: neither drawn nor shaded
            mean = np.where(band.mean > 0, band.mean, np.nan)
            lo = np.where(np.isfinite(band.se) & (lo > 0), lo, np.nan)
        draw_band(ax, ref.tau, mean, lo, hi, BOLTZMANN_STYLE["color"],
                  label=label if q == "T" else None, line=BOLTZMANN_STYLE, alpha=0.2)


def draw_closure(ax: "Axes", ref: BoltzmannCurve, theory_of: dict[str, np.ndarray],
                 theory: str, band: str | None = "se") -> list[Band]:
    """DSMC/theory - 1 of T and R (the closure part) on a residual axis: dotted, in the
    quantity's colour, over its band; returns the two deviations."""
    out = []
    for q in ("T", "R"):
        d = ref.closure(q, theory_of[q])
        draw_residual(ax, ref.tau, d, COLORS[q], label=f"{q}: DSMC vs {theory} (closure)",
                      band=band if ref.replicas > 1 else None, linestyle=":")
        out.append(d)
    return out


def _pct(x: Any) -> str:
    return "–" if x is None else f"{100 * x:+.1f}%"


def split_text(split: Mapping[str, Any], theory: str) -> str | None:
    """The server's split at the last sample, in words: "T: total -1.7% = closure +1.8%,
    spatial -3.5%" a quantity; None when the theory has none."""
    parts = (split.get("theory") or {}).get(theory) or {}
    if parts.get("error") or not (parts.get("T") and parts.get("R")):
        return None
    lines = [f"split vs {theory} at the end (DSMC ×{split.get('replicas')}):"]
    for q in ("T", "R"):
        p = parts[q]
        lines.append(f"{q}: total {_pct(p['total']['final'])} = closure "
                     f"{_pct(p['closure']['final'])}, spatial {_pct(p['spatial']['final'])}")
    return "\n".join(lines)


def _write_split(ax: "Axes", ref: BoltzmannCurve, theory: str) -> None:
    text = split_text(ref.split, theory)
    if text:
        ax.text(0.01, 0.96, text, transform=ax.transAxes, fontsize="x-small", va="top",
                ha="left", color="0.15", zorder=Z_THEORY + 1,
                bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "0.8", "pad": 2.5})


def finish_residual_axes(ax: "Axes", theory: str, percent: bool = False,
                         xlabel: str | None = TAU_LABEL) -> None:
    """Log time axis, the zero line (in the theory's colour, under the residuals), the y label
    naming the theory."""
    ax.axhline(0.0, zorder=Z_BAND - 0.5, linewidth=0.9,
               color=THEORY_STYLES.get(theory, {}).get("color", "black"))
    ax.set_xscale("log")
    ax.set_ylabel(f"simulation / {theory} − 1" + (" (%)" if percent else ""))
    if xlabel:
        ax.set_xlabel(xlabel)
    ax.grid(True, which="major", alpha=0.3)


def limit_residuals(ax: "Axes", tau: np.ndarray, deviations: Sequence[Band], band: str = "se",
                    start: float = HCS_START, scale: float = 1.0) -> None:
    """Scale the residual axis to the residuals from ``start`` on (tau >= 1: after about one
    collision per particle, where the homogeneous cooling state the theory describes has set
    in; the first collisions' large relative scatter of a still tiny R would flatten the rest),
    and shade the earlier times, whose residuals may run off the axis."""
    tau = np.asarray(tau, dtype=float)
    late = tau >= start
    edges = [np.abs(e[late]) for d in deviations for e in d.interval(band)]
    values = np.concatenate(edges) if edges else np.array([])
    values = values[np.isfinite(values)]
    if values.size:
        top = max(0.02, 1.15 * float(values.max())) * scale
        ax.set_ylim(-top, top)
    shown = tau[tau > 0]
    if shown.size and shown.min() < start:
        ax.axvspan(shown.min(), min(start, shown.max()), color="0.92", zorder=0, linewidth=0)
        ax.text(0.01, 0.04, r"$\tau < 1$: first collisions", transform=ax.transAxes,
                fontsize="x-small", color="0.35", va="bottom")


def label_curve_axes(ax: "Axes", xlabel: str | None = TAU_LABEL,
                     ylabel: str | None = ENERGY_LABEL) -> None:
    """Log-log axes labelled with what tau, T and R are, and a light grid."""
    ax.set_xscale("log")
    ax.set_yscale("log")
    if xlabel:
        ax.set_xlabel(xlabel)
    if ylabel:
        ax.set_ylabel(ylabel)
    ax.grid(True, which="major", alpha=0.3)


def _check_theory(theory: str) -> None:
    if theory not in THEORIES:
        raise ValueError(f'theory must be "consistent" or "paper", got {theory!r}')


# ------------------------------------------------------------------------- one job
def plot_result(result: "Result", ax: "Axes | None" = None,
                theories: tuple[str, ...] = ("paper", "consistent"),
                title: str | None = None, theory: str = DEFAULT_THEORY,
                residual_ax: "Axes | None" = None) -> "Axes":
    """Draw ``result``'s T and R (markers) against ``theories`` (lines, the last on top) on
    log-log axes; returns the curve Axes.

    Without ``ax`` a figure with a residual panel under the curves is made (simulation/theory
    - 1 against ``theory``, consistent by default); with ``ax`` only the curves are drawn
    there, and the residuals on ``residual_ax`` if one is given.  A theory the server did not
    compute for this job (e.g. cohesion > 0) is named in the legend as unavailable."""
    from .errors import TheoryUnavailableError
    _need_matplotlib()
    _check_theory(theory)
    if ax is None:
        import matplotlib.pyplot as plt
        fig, (ax, residual_ax) = plt.subplots(
            2, 1, figsize=(6.4, 6.4), sharex=True, gridspec_kw={"height_ratios": [3, 1.2]},
            layout="constrained")
    label_curve_axes(ax)  # the time axis labelled on both panels: each reads alone
    tau = result.tau
    for q in ("T", "R"):
        draw_band(ax, tau, result.T if q == "T" else result.R, None, None, COLORS[q],
                  label=f"{q} simulation", marker=MARKERS[q], every=1, markersize=4.5)
    ref = result.boltzmann
    if ref is not None:
        draw_boltzmann(ax, ref)
    for name in theories:
        try:
            th = result.theory(name)
        except TheoryUnavailableError:
            ax.plot([], [], linestyle="none", label=f"{name} theory: unavailable")
            continue
        for q in ("T", "R"):
            draw_theory(ax, th.tau, th.T if q == "T" else th.R, name,
                        label=f"{q} theory ({name})")
    ax.set_title(title if title is not None else default_title(result), fontsize="medium")
    # lower right: below the late curves, clear of the early R (which starts near 0)
    ax.legend(fontsize="small", frameon=False, loc="lower right")
    if residual_ax is not None:
        _residuals_of_result(result, residual_ax, theory)
    return ax


def _residuals_of_result(result: "Result", ax: "Axes", theory: str) -> None:
    from .errors import TheoryUnavailableError
    try:
        th = result.theory(theory)
    except TheoryUnavailableError as exc:
        ax.text(0.5, 0.5, str(exc), transform=ax.transAxes, ha="center", va="center",
                fontsize="small", wrap=True)
    else:
        deviations = []
        ref = result.boltzmann
        for q in ("T", "R"):
            sim = result.T if q == "T" else result.R
            d = relative_deviation(sim, th.T if q == "T" else th.R)
            deviations.append(Band(d, np.full(d.shape, np.nan), d, d,
                                   np.ones(d.shape, dtype=int)))
            draw_residual(ax, result.tau, deviations[-1], COLORS[q],
                          label=q if ref is None else f"{q}: simulation vs {theory}")
        if ref is not None:
            deviations += draw_closure(ax, ref, {"T": th.T, "R": th.R}, theory)
            _write_split(ax, ref, theory)
        limit_residuals(ax, result.tau, deviations)
        ax.legend(fontsize="x-small" if ref is not None else "small", frameon=False,
                  loc="upper right" if ref is None else "lower right", ncol=2)
    finish_residual_axes(ax, theory)


def save_plot(result: "Result", path: str, theories: tuple[str, ...] = ("paper", "consistent"),
              dpi: int = 120, theory: str = DEFAULT_THEORY) -> str:
    """Draw ``result`` (see :func:`plot_result`, with its residual panel) into an image file
    (format from the suffix: png, pdf, svg...) without pyplot; returns the path."""
    fig = _figure((6.4, 6.4))
    ax, rax = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1.2]})
    plot_result(result, ax=ax, theories=theories, theory=theory, residual_ax=rax)
    fig.savefig(path, dpi=dpi)
    return path


def _figure(size: tuple[float, float]) -> "Figure":
    """A figure on an Agg canvas, without pyplot."""
    _need_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


# ------------------------------------------------------------------------- sweeps
def plot_point(point: Point, ax: "Axes", residual_ax: "Axes | None" = None,
               theory: str = DEFAULT_THEORY, band: str = "se", title: str | None = None,
               xlabel: bool = True, ylabel: bool = True) -> None:
    """One point of a sweep: T and R (replica mean, band) against both theories on ``ax``,
    their deviation from ``theory`` on ``residual_ax``."""
    label_curve_axes(ax, xlabel=TAU_LABEL if xlabel and residual_ax is None else None,
                     ylabel=ENERGY_LABEL if ylabel else None)
    n = point.n_replicas
    for q in ("T", "R"):
        b = point.band(q)
        lo, hi = b.interval(band)
        draw_band(ax, point.tau, b.mean, lo, hi, COLORS[q], marker=MARKERS[q],
                  label=f"{q}: simulation, {BAND_TEXT[band]} of {n} replicas")
    if point.boltzmann is not None:
        draw_boltzmann(ax, point.boltzmann)
    for name in reversed(THEORIES):  # the default theory last, on top
        if point.has_theory(name):
            for q in ("T", "R"):
                draw_theory(ax, point.tau, point.theory(q, name), name,
                            label=f"{name} theory" if q == "T" else None)
        else:
            ax.plot([], [], label=f"{name} theory: unavailable", **THEORY_STYLES[name])
    ax.set_title(title if title is not None else point_title(point.params), fontsize="medium")
    if residual_ax is None:
        return
    if point.has_theory(theory):
        deviations = [point.deviation(q, theory) for q in ("T", "R")]
        for q, d in zip(("T", "R"), deviations):
            draw_residual(residual_ax, point.tau, d, COLORS[q], label=f"{q} vs {theory}",
                          band=band)
        if point.boltzmann is not None:
            deviations += draw_closure(residual_ax, point.boltzmann, {
                q: point.theory(q, theory) for q in ("T", "R")}, theory, band)
            _write_split(residual_ax, point.boltzmann, theory)
        limit_residuals(residual_ax, point.tau, deviations, band)
    else:
        residual_ax.text(0.5, 0.5, f"{theory} theory unavailable:\n"
                         f"{point.theory_errors.get(theory, 'not computed')}",
                         transform=residual_ax.transAxes, ha="center", va="center",
                         fontsize="small", wrap=True)
    finish_residual_axes(residual_ax, theory, xlabel=TAU_LABEL if xlabel else None)
    if not ylabel:
        residual_ax.set_ylabel("")


def _legend_of(axes: Sequence["Axes"]) -> tuple[list[Any], list[str]]:
    """The legend entries of the first of ``axes``, then those of the others it lacks (a point
    with a DSMC reference beside points without one)."""
    handles: list[Any] = []
    labels: list[str] = []
    for ax in axes:
        for h, label in zip(*ax.get_legend_handles_labels()):
            if label not in labels:
                handles.append(h)
                labels.append(label)
    return handles, labels


def _legend_below(fig: "Figure", handles: list[Any], labels: list[str], ncol: int = 3) -> None:
    """The figure's legend under its panels (constrained layout makes room for it) in as many
    columns, up to ``ncol``, as fit the figure's width: a one-point sweep's figure is too
    narrow for three columns of these labels, which would run off both edges.  The figure
    grows by the height the extra rows take, so the panels keep their size."""
    planned: float | None = None  # the height of the ncol-column legend the size allows for
    for n in range(min(ncol, len(labels)), 0, -1):
        legend = fig.legend(handles, labels, loc="outside lower center", ncol=n,
                            fontsize="small", frameon=False)
        box = legend.get_window_extent()
        planned = box.height if planned is None else planned
        if n > 1 and box.width > fig.bbox.width:
            legend.remove()
            continue
        width, height = fig.get_size_inches()
        fig.set_size_inches(width, height + (box.height - planned) / fig.dpi)
        return


def plot_sweep(points: Sequence[Point], theory: str = DEFAULT_THEORY, band: str = "se",
               title: str | None = None, ncols: int | None = None,
               path: str | None = None, dpi: int = 120) -> "Figure":
    """Every point of a sweep in its own column: curves on top, residuals against ``theory``
    below, one legend for the figure under them (in as many columns as fit its width).
    Returns the Figure (saved to ``path`` without pyplot when given)."""
    _need_matplotlib()
    _check_theory(theory)
    if band not in BAND_TEXT:
        raise ValueError(f'band must be "se", "2se" or "range", got {band!r}')
    if not points:
        raise ValueError("nothing to plot: the sweep has no done jobs")
    ncols = ncols or min(3, len(points))
    nrows = math.ceil(len(points) / ncols)
    size = (4.3 * ncols + 0.6, 5.0 * nrows + 0.9)
    if path is not None:
        fig = _figure(size)
    else:
        import matplotlib.pyplot as plt
        fig = plt.figure(figsize=size, layout="constrained")
    grid = fig.add_gridspec(2 * nrows, ncols, height_ratios=[3, 1.3] * nrows)
    curves: list[Axes] = []
    residuals: list[Axes] = []
    for i, point in enumerate(points):  # one scale for all points: they compare at a glance
        row, col = divmod(i, ncols)
        ax = fig.add_subplot(grid[2 * row, col], sharey=curves[0] if curves else None)
        rax = fig.add_subplot(grid[2 * row + 1, col], sharex=ax)
        ax.tick_params(labelbottom=False)
        last_row = row == nrows - 1 or i + ncols >= len(points)
        plot_point(point, ax, rax, theory=theory, band=band, xlabel=last_row,
                   ylabel=col == 0)
        curves.append(ax)
        residuals.append(rax)
    top = max(max(abs(y) for y in rax.get_ylim()) for rax in residuals)
    for rax in residuals:
        rax.set_ylim(-top, top)
    handles, labels = _legend_of(curves)
    rh, rl = _legend_of(residuals)
    _legend_below(fig, handles + rh, labels + [f"residual: {x}" for x in rl])
    if title:
        fig.suptitle(title, fontsize="medium")
    if path is not None:
        fig.savefig(path, dpi=dpi)
    return fig
