"""``Sweep.plot()``, ``Result.plot()`` and ``roughgas plot --sweep/--job`` against a real server:
per point the replica mean over its band, both theories in their own colours and line styles
above the markers, the residual panel against the consistent theory by default (the paper's one
argument away), log-log, labelled axes."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
from matplotlib.colors import to_rgba  # noqa: E402

import roughgas  # noqa: E402
from roughgas.cli import main  # noqa: E402
from roughgas.plotting import BOLTZMANN_LABEL, BOLTZMANN_STYLE, THEORY_STYLES  # noqa: E402
from roughgas.sweep import without_references  # noqa: E402

from .conftest import SMALL, TOKEN  # noqa: E402

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _curve_and_residual_axes(fig):
    curves = [ax for ax in fig.axes if ax.get_yscale() == "log"]
    residuals = [ax for ax in fig.axes if ax.get_yscale() == "linear"]
    return curves, residuals


def _lines(ax, label_part: str):
    return [ln for ln in ax.get_lines() if label_part in (ln.get_label() or "")]


def test_sweep_plot_draws_every_point_with_band_theories_and_residuals(sweep34, tmp_path):
    path = tmp_path / "sweep.png"
    fig = sweep34.plot(path=str(path))
    assert path.read_bytes()[:8] == PNG_MAGIC and path.stat().st_size > 30_000
    points = sweep34.points()
    curves, residuals = _curve_and_residual_axes(fig)
    assert len(curves) == len(residuals) == 3
    for ax, rax, point in zip(curves, residuals, points):
        assert ax.get_xscale() == "log" and rax.get_xscale() == "log"
        assert f"{point.params['eps']:g}" in ax.get_title()
        # the replica mean as markers: the mean of the 4 replicas at the samples shown
        (t_mean,) = _lines(ax, "T: simulation, mean ± SE of 4 replicas")
        sel = np.isin(point.tau, t_mean.get_xdata())
        np.testing.assert_allclose(t_mean.get_ydata(), point.band("T").mean[sel])
        # the band: mean -+ standard error, shaded under the markers
        bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
        assert len(bands) == 2 and all(b.get_zorder() < t_mean.get_zorder() for b in bands)
        # both theories above the markers, in distinct colours and line styles
        consistent = [ln for ln in ax.get_lines() if ln.get_linestyle() == "-"
                      and to_rgba(ln.get_color()) == to_rgba("black")]
        paper = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"
                 and to_rgba(ln.get_color()) == to_rgba(THEORY_STYLES["paper"]["color"])]
        assert len(consistent) == len(paper) == 2  # T and R each
        assert all(ln.get_zorder() > t_mean.get_zorder() for ln in consistent + paper)
        T_line = max(consistent, key=lambda ln: ln.get_ydata()[-1])  # T lies above R late
        np.testing.assert_allclose(T_line.get_ydata(), point.theory("T", "consistent")[
            point.tau > 0])
        # the residual against the consistent theory: its mean line is the deviation's mean
        (t_res,) = _lines(rax, "T vs consistent")
        dev = point.deviation("T", "consistent").mean
        np.testing.assert_allclose(t_res.get_ydata(), dev[(point.tau > 0) & np.isfinite(dev)])
    # labels say what tau, T and R are (the left column's y labels serve its row); one legend
    # for the figure names the theories
    assert residuals[0].get_ylabel() == "simulation / consistent − 1"
    assert "reduced time" in residuals[0].get_xlabel()
    assert "T_{tr}(0)" in curves[0].get_ylabel() and "T_{rot}" in curves[0].get_ylabel()
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "consistent theory" in texts and "paper theory" in texts
    assert fig.get_suptitle().startswith(f"sweep {sweep34.id}")


def test_sweep_plot_theory_paper_and_range_band(sweep34, tmp_path):
    fig = sweep34.plot(path=str(tmp_path / "paper.svg"), theory="paper", band="range")
    point = sweep34.points()[0]
    curves, residuals = _curve_and_residual_axes(fig)
    assert "paper" in residuals[0].get_ylabel()
    (t_res,) = _lines(residuals[0], "T vs paper")
    dev = point.deviation("T", "paper").mean
    np.testing.assert_allclose(t_res.get_ydata(), dev[(point.tau > 0) & np.isfinite(dev)])
    # the range band spans the replicas' min..max of T
    t_band = curves[0].collections[0]
    ys = t_band.get_paths()[0].vertices[:, 1]
    sel = point.tau > 0
    b = point.band("T")
    assert ys.min() == pytest.approx(b.lo[sel].min()) and ys.max() == pytest.approx(
        b.hi[sel].max())
    assert "mean, range of 4 replicas" in curves[0].get_lines()[0].get_label()
    with pytest.raises(ValueError, match="theory must be"):
        sweep34.plot(path=str(tmp_path / "x.png"), theory="other")


def test_result_plot_defaults_to_consistent_with_both_theories(sweep34):
    import matplotlib.pyplot as plt
    r = sweep34.results()[0]
    ax = r.plot()
    try:
        fig = ax.figure
        curves, residuals = _curve_and_residual_axes(fig)
        assert curves == [ax] and len(residuals) == 1
        assert "consistent" in residuals[0].get_ylabel()
        labels = [ln.get_label() for ln in ax.get_lines()]
        assert "T theory (paper)" in labels and "T theory (consistent)" in labels
        # the consistent theory is drawn last: on top of the paper's
        assert labels.index("R theory (consistent)") > labels.index("R theory (paper)")
        (t_res,) = _lines(residuals[0], "T")
        dev = r.T / r.theory().T - 1.0  # Result.theory() is the consistent theory
        np.testing.assert_allclose(t_res.get_ydata(), dev[r.tau > 0])
        assert r.theory().theory == "consistent"
    finally:
        plt.close("all")
    ax = r.plot(theory="paper")
    try:
        assert "paper" in [a for a in ax.figure.axes if a is not ax][0].get_ylabel()
    finally:
        plt.close("all")


def test_cli_plot_sweep_and_job(sweep34, server, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("ROUGHGAS_URL", server.url)
    out = tmp_path / "sweep.png"
    assert main(["plot", "--sweep", str(sweep34.id), "-o", str(out)]) == 0
    assert capsys.readouterr().out.strip() == str(out) and out.read_bytes()[:8] == PNG_MAGIC
    job = sweep34.results()[0].id
    for argv in (["plot", "--job", str(job)], ["plot", str(job)]):
        png = tmp_path / f"job-{len(argv)}.png"
        assert main([*argv, "-o", str(png), "--theory", "paper"]) == 0
        assert png.read_bytes()[:8] == PNG_MAGIC
    with pytest.raises(SystemExit) as info:
        main(["plot", str(job), "--sweep", str(sweep34.id), "-o", str(out)])
    assert info.value.code == 2
    assert "not allowed with" in capsys.readouterr().err


@pytest.fixture(scope="module")
def both_methods(server):
    """A finished sweep of 2 points (eps 0.95 and 0.85 at mu 0.25, beta0 0.5: a collision rule
    no other client test uses) run by both methods, 2 replicas each."""
    with roughgas.Client(server.url, token=TOKEN) as c:
        sweep = c.submit(eps=[0.95, 0.85], mu=0.25, beta0=0.5, method=["edmd", "dsmc"],
                         replicas=2, seed=97, label="both methods", **SMALL)
        sweep.wait(progress=False, timeout=180)
        assert sweep.status.counts.done == 8
        yield sweep


def test_the_dsmc_reference_is_a_result_and_drawn_with_its_split(both_methods, tmp_path):
    """Result.boltzmann is the mean of the point's DSMC jobs; Sweep.plot draws it on each
    event-driven point (the DSMC points are not panels of their own), in its own style, and
    in the residual panel DSMC/theory - 1 with the server's split written out."""
    results = both_methods.results()
    edmd = [r for r in results if r.params["method"] == "edmd"]
    dsmc = [r for r in results if r.params["method"] == "dsmc"]
    ref = edmd[0].boltzmann
    mine = [r for r in dsmc if r.params["eps"] == edmd[0].params["eps"]]
    assert ref.job_ids == tuple(r.id for r in mine) and ref.replicas == 2
    np.testing.assert_allclose(ref.T, np.mean([r.T for r in mine], axis=0), rtol=1e-13)
    assert dsmc[0].boltzmann is None and dsmc[0].boltzmann_split is None
    split = edmd[0].boltzmann_split["theory"]["consistent"]["T"]
    assert 1 + split["total"]["final"] == pytest.approx(
        (1 + split["closure"]["final"]) * (1 + split["spatial"]["final"]))
    fig = both_methods.plot(path=str(tmp_path / "both.png"))
    curves, residuals = _curve_and_residual_axes(fig)
    assert len(curves) == len(residuals) == 2  # the event-driven points only
    shown = without_references(both_methods.points())
    assert len(both_methods.points()) == 4 and len(shown) == 2
    for ax, rax, point in zip(curves, residuals, shown):
        assert point.params["method"] == "edmd" and point.boltzmann is not None
        (line,) = _lines(ax, BOLTZMANN_LABEL)
        assert to_rgba(line.get_color()) == to_rgba(BOLTZMANN_STYLE["color"])
        assert line.get_linestyle() != "-"  # its own dots (matplotlib calls any dash "--")
        b = point.boltzmann
        np.testing.assert_allclose(line.get_ydata(), b.T[(b.tau > 0) & (b.T > 0)])
        (closure,) = _lines(rax, "T: DSMC vs consistent (closure)")
        want = b.T / point.theory("T", "consistent") - 1.0
        np.testing.assert_allclose(closure.get_ydata(), want[b.tau > 0])
        words = " ".join(t.get_text() for t in rax.texts)
        c = b.split["theory"]["consistent"]["T"]["closure"]["final"]
        assert f"closure {100 * c:+.1f}%" in words
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert BOLTZMANN_LABEL in texts


def test_result_plot_and_cli_plot_job_draw_the_dsmc_reference(both_methods, server, tmp_path,
                                                                monkeypatch):
    import matplotlib.pyplot as plt
    r = next(r for r in both_methods.results() if r.params["method"] == "edmd")
    ax = r.plot()
    try:
        (line,) = _lines(ax, BOLTZMANN_LABEL)
        b = r.boltzmann
        np.testing.assert_allclose(line.get_ydata(), b.T[(b.tau > 0) & (b.T > 0)])
        (rax,) = [a for a in ax.figure.axes if a is not ax]
        assert _lines(rax, "R: DSMC vs consistent (closure)")
        assert any("spatial" in t.get_text() for t in rax.texts)
    finally:
        plt.close("all")
    monkeypatch.setenv("ROUGHGAS_URL", server.url)
    png = tmp_path / "job.png"
    assert main(["plot", "--job", str(r.id), "-o", str(png)]) == 0
    assert png.read_bytes()[:8] == PNG_MAGIC


@pytest.fixture(scope="module")
def one_point(server):
    """A finished sweep of one point (eps 0.95, mu 0.25, beta0 0.5) by both methods, 2
    replicas each: a single panel with the longest legend (DSMC and its closure entries)."""
    with roughgas.Client(server.url, token=TOKEN) as c:
        sweep = c.submit(eps=0.95, mu=0.25, beta0=0.5, method=["edmd", "dsmc"], replicas=2,
                         seed=98, label="one point", **SMALL)
        sweep.wait(progress=False, timeout=180)
        assert sweep.status.counts.done == 4
        yield sweep


@pytest.mark.parametrize("which", ["one_point", "both_methods", "sweep34"])
def test_the_sweep_legend_lies_inside_the_figure(which, request, tmp_path):
    """For 1, 2 and 3 points the figure's legend, drawn, lies within the figure (a one-point
    figure is too narrow for three columns of these labels: they ran off both edges), below
    every panel and its labels; the panels of one point are as tall as those of three."""
    sweep = request.getfixturevalue(which)
    fig = sweep.plot(path=str(tmp_path / f"{which}.png"))
    fig.canvas.draw()  # at the figure's own dpi: what savefig drew, in the figure's pixels
    renderer = fig.canvas.get_renderer()
    (legend,) = fig.legends
    box, page = legend.get_window_extent(renderer), fig.bbox
    assert page.x0 <= box.x0 and box.x1 <= page.x1 and page.y0 <= box.y0 and box.y1 <= page.y1, (
        which, box.bounds, page.bounds)
    for text in legend.get_texts():  # each label whole, not only the legend's frame
        t = text.get_window_extent(renderer)
        assert page.x0 <= t.x0 and t.x1 <= page.x1, (which, text.get_text(), t.bounds)
    # below the panels: the padded boxes may touch by a pixel or two, no more
    assert all(box.y1 <= ax.get_tightbbox(renderer).y0 + 3.0 for ax in fig.axes), which
    curves, _ = _curve_and_residual_axes(fig)
    assert len(curves) == {"one_point": 1, "both_methods": 2, "sweep34": 3}[which]
    if which == "one_point":
        texts = [t.get_text() for t in legend.get_texts()]
        assert BOLTZMANN_LABEL in texts and any("closure" in t for t in texts)
        three = request.getfixturevalue("sweep34").plot(path=str(tmp_path / "three.png"))
        three.canvas.draw()
        tall = _curve_and_residual_axes(three)[0][0].get_window_extent(
            three.canvas.get_renderer()).height
        assert curves[0].get_window_extent(renderer).height == pytest.approx(tall, rel=0.05)
