"""Plots of results against the theory, in the style of the paper's figures: log-log axes,
simulation as open markers (T circles, R squares), the theories as lines ("paper" solid,
"consistent" dashed), T in blue and R in red.

matplotlib is optional (``pip install 'roughgas[plot]'``).  When no Axes is given,
:func:`plot_result` makes a figure through pyplot (so notebooks show it); :func:`save_plot`
never touches pyplot: it draws on an Agg canvas and works without a display.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import TheoryUnavailableError

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

    from .sweep import Result

__all__ = ["plot_result", "save_plot"]

COLORS = {"T": "#1f4e9c", "R": "#c0392b"}
MARKERS = {"T": "o", "R": "s"}
LINESTYLES = {"paper": "-", "consistent": "--"}


def _need_matplotlib() -> Any:
    try:
        import matplotlib
    except ImportError as exc:
        raise ImportError("plotting needs matplotlib: pip install 'roughgas[plot]'") from exc
    return matplotlib


def _fmt(v: Any) -> str:
    """A parameter for a LaTeX title: numbers as %g ("inf" as the infinity sign)."""
    return f"{v:g}".replace("inf", r"\infty") if isinstance(v, (int, float)) else str(v)


def default_title(result: "Result") -> str:
    p = result.params
    parts = [rf"$\varepsilon={_fmt(p.get('eps'))}$", rf"$\mu={_fmt(p.get('mu'))}$",
             rf"$\beta_0={_fmt(p.get('beta0'))}$"]
    if "n_particles" in p:
        parts.append(f"N={p['n_particles']}")
    return f"job {result.id}: " + ", ".join(parts)


def plot_result(result: "Result", ax: "Axes | None" = None,
                theories: tuple[str, ...] = ("paper", "consistent"),
                title: str | None = None) -> "Axes":
    """Draw ``result``'s T and R against the given theories on log-log axes; returns the Axes.

    Points with tau <= 0 or a non-positive value cannot be shown on log axes and are left out.
    A theory the server did not compute for this job (e.g. cohesion > 0) is named in the legend
    as unavailable instead of drawn."""
    _need_matplotlib()
    if ax is None:
        import matplotlib.pyplot as plt
        _, ax = plt.subplots(figsize=(6.4, 4.8))
    tau = result.tau
    for q in ("T", "R"):
        y = result.T if q == "T" else result.R
        ok = (tau > 0) & (y > 0) & np.isfinite(y)
        ax.plot(tau[ok], y[ok], linestyle="none", marker=MARKERS[q], markersize=4.5,
                markerfacecolor="none", markeredgecolor=COLORS[q], label=f"{q} simulation")
    for name in theories:
        try:
            th = result.theory(name)
        except TheoryUnavailableError:
            ax.plot([], [], linestyle="none", label=f"{name} theory: unavailable")
            continue
        for q in ("T", "R"):
            y = th.T if q == "T" else th.R
            ok = (th.tau > 0) & (y > 0) & np.isfinite(y)
            ax.plot(th.tau[ok], y[ok], color=COLORS[q], linestyle=LINESTYLES.get(name, ":"),
                    linewidth=1.4, label=f"{q} theory ({name})")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"$\tau$")
    ax.set_ylabel(r"$T(\tau)/T(0)$,  $R(\tau)/T(0)$")
    ax.set_title(title if title is not None else default_title(result), fontsize="medium")
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize="small", frameon=False, loc="best")
    return ax


def save_plot(result: "Result", path: str, theories: tuple[str, ...] = ("paper", "consistent"),
              dpi: int = 120) -> str:
    """Draw ``result`` (see :func:`plot_result`) into an image file (format from the suffix:
    png, pdf, svg...) without pyplot; returns the path."""
    _need_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(6.4, 4.8))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    plot_result(result, ax=ax, theories=theories)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    return path
