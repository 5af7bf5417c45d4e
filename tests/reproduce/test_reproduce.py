"""The quick reproduction end to end: ``python -m reproduce.run --quick`` into a temporary folder
(a real roughgas-server with 2 real worker processes on a temporary database, the sweeps
submitted with the client, the figures and the report regenerated from the database), then
checks that every figure and every table row is there and every number in the tables is finite,
and that a second run reuses every stored job and only redraws.

No ``__init__.py`` here on purpose: a package ``tests/reproduce`` would be imported as
``reproduce`` and shadow the top-level ``reproduce`` package under test.
"""
from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import time
from itertools import combinations
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from reproduce import figures  # noqa: E402

MODE = figures.QUICK
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def run_quick(tmp: Path) -> tuple[subprocess.CompletedProcess, float]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROUGHGAS_")}
    env["MPLBACKEND"] = "Agg"
    t0 = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-m", "reproduce.run", "--quick", "--no-progress", "--out",
         str(tmp / "out"), "--db", str(tmp / "quick.db"), "--workers", "2"],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    return proc, time.monotonic() - t0


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("reproduce")
    proc, wall = run_quick(tmp)
    assert proc.returncode == 0, f"reproduce.run failed:\n{proc.stdout}\n{proc.stderr}"
    return tmp, proc, wall


def expected_rows() -> dict[str, int]:
    m = MODE
    n_snap_pairs = len(list(combinations(m.snapshot_taus, 2)))
    n_cross = len(m.crossover_mu)
    n_beta = len(m.beta_mins)
    small_finite = len([mu for mu in m.size_mu if mu != math.inf]) * len(m.size_eps)
    rows = {
        "verdicts": 10,
        "fig1.gamma0": 8,
        "fig2.late": 1, "fig2.deviation": 2,
        "fig3.late": 1, "fig3.deviation": 2,
        "fig4.phases": len(m.grid_eps), "fig4.agreement": 2,
        "fig5.critical": 3, "fig5.zeros": 6,
        "fig6.agreement": 2, "fig6.ratios": len(m.grid_eps) * len(m.ratio_mu),
        "fig7.late": n_cross, "fig7.end": n_cross, "fig7.deviation": 2 * n_cross,
        "fig8.late": 1, "fig8.deviation": 2, "fig8.sizes": len(m.sizes) + 1,
        "fig9.distribution": 5, "fig9.persistence": len(figures.FAST_SETS) * n_snap_pairs,
        "fig10.plateau": n_beta, "fig10.late": n_beta, "fig10.deviation": 2 * n_beta,
        "theories.evidence": 3 + len([mu for mu in m.crossover_mu if mu > 0])
        + (small_finite if m.sizes else 0),
        "theories.grid": len(m.grid_eps),
        # the closure/spatial split: per split time, 2 theories x (T, R)
        "fig2.split": 4 * n_split(m, "fig2", (1e4,)), "fig3.split": 4 * n_split(m, "fig3", (1e3,)),
        "fig7.split": 4 * n_cross, "fig8.split": 4 * n_split(m, "fig8", ()),
        "fig4.split": 2, "fig6.split": len(m.grid_eps) * len(m.ratio_mu),
        "fig9.spinners": 3 * len(m.spinner_taus),  # EDMD, DSMC at large N and at EDMD's N
    }
    if m.sizes:
        rows["sizes"] = len(m.size_eps) * len(m.size_mu) * (len(m.sizes) + 1)
    return rows


def n_split(m, key: str, taus) -> int:
    """How many times a figure's split is evaluated at (evidence.split_taus)."""
    return len({t for t in taus if t < m.tau[key]} | {m.tau[key]})


def numbers(cell):
    if isinstance(cell, bool):
        return
    if isinstance(cell, (int, float)):
        yield float(cell)
    elif isinstance(cell, list):
        for c in cell:
            yield from numbers(c)


def test_quick_reproduction_within_budget(quick):
    _, _, wall = quick
    assert wall < 180.0, f"the quick reproduction took {wall:.0f}s (budget 3 minutes)"


def test_every_figure_is_drawn(quick):
    tmp, _, _ = quick
    for _, fname in figures.FIGURES:
        path = tmp / "out" / fname
        assert path.exists(), f"missing figure {fname}"
        data = path.read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 10_000, f"{fname} is not a real PNG"


def test_every_table_row_is_there_and_finite(quick):
    tmp, _, _ = quick
    out = json.loads((tmp / "out" / "tables.json").read_text())
    tables = out["tables"]
    for name, n in expected_rows().items():
        assert name in tables, f"table {name} missing from the report"
        assert len(tables[name]["rows"]) == n, (name, len(tables[name]["rows"]), n)
    for name, t in tables.items():
        for row in t["rows"]:
            assert len(row) == len(t["columns"]), (name, row)
            for cell in row:
                assert cell is not None, (name, row)
                if isinstance(cell, list):  # [mean, spread]; a missing spread null, not 0
                    assert len(cell) == 2 and isinstance(cell[0], (int, float)), (name, row)
                    assert cell[1] is None or isinstance(cell[1], (int, float)), (name, row)
                for x in numbers(cell):
                    assert math.isfinite(x), f"non-finite number in {name}: {row}"
    assert [v["figure"] for v in out["verdicts"]] == [str(i) for i in range(1, 11)]
    for v in out["verdicts"]:
        assert re.match(r"(reproduced|differs|not testable)", v["verdict"]), v


def test_report_is_complete(quick):
    tmp, _, _ = quick
    md = (tmp / "out" / "REPRODUCTION.md").read_text()
    tables = json.loads((tmp / "out" / "tables.json").read_text())["tables"]
    for _, fname in figures.FIGURES:
        assert f"({fname})" in md or f"/{fname})" in md, f"{fname} not linked from the report"
    for i in range(1, 11):
        assert f"## Figure {i}:" in md
    assert "## The two theories" in md and "## How this was produced" in md
    # every table row is rendered: table lines = rows + a header and a separator per table
    table_lines = [ln for ln in md.splitlines() if ln.startswith("|")]
    assert len(table_lines) == sum(len(t["rows"]) + 2 for t in tables.values())
    bad = re.search(r"\b([Nn]a[Nn]|-?inf|Infinity|None)\b", md)
    assert not bad, f"unformatted value in the report: {md[bad.start() - 80:bad.end() + 20]!r}"


def test_second_run_reuses_every_job(quick):
    tmp, _, _ = quick
    proc, _ = run_quick(tmp)
    assert proc.returncode == 0, proc.stderr
    m = re.search(r"simulations: (\d+) new jobs, (\d+) reused", proc.stderr)
    assert m, proc.stderr
    assert int(m.group(1)) == 0 and int(m.group(2)) > 0, m.group(0)


def test_report_regenerates_from_the_database_alone(quick, tmp_path):
    tmp, _, _ = quick
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROUGHGAS_")}
    proc = subprocess.run(
        [sys.executable, "-m", "reproduce.report", "--quick", "--db", str(tmp / "quick.db"),
         "--out", str(tmp_path / "again")], cwd=ROOT, env=env, capture_output=True, text=True,
        timeout=120)
    assert proc.returncode == 0, proc.stderr
    a = json.loads((tmp / "out" / "tables.json").read_text())
    b = json.loads((tmp_path / "again" / "tables.json").read_text())
    assert a["tables"] == b["tables"] and a["verdicts"] == b["verdicts"]


#: the figures that compare with theory and so carry the DSMC curve (issue 12)
DSMC_FIGURES = ("fig2", "fig3", "fig4", "fig6", "fig7", "fig8", "fig9")


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # NaN-only columns (generate() too)
def test_every_theory_figure_draws_the_dsmc_reference(quick, monkeypatch):
    """Each figure comparing with theory has the Boltzmann (DSMC) entry in a legend and draws
    it: a broad DSMC-style line with finite data (a star or dot marker in figures 4 and 6)."""
    from reproduce.data import Store
    tmp, _, _ = quick
    drawn = {}

    def keep(fig, path, *a, **k):
        drawn[Path(path).stem] = fig
    monkeypatch.setattr(figures, "finish", keep)
    store = Store.open(str(tmp / "quick.db"))
    try:
        for key in DSMC_FIGURES:
            figures.PLOTS[key](store, MODE, str(tmp / f"{key}.png"))
            fig = drawn.pop(key)
            legends = [lg for ax in fig.axes for lg in [ax.get_legend()] if lg] + fig.legends
            texts = [t.get_text() for lg in legends for t in lg.get_texts()]
            assert any(figures.DSMC_LABEL in t for t in texts), (key, texts)
            lines = [ln for ax in fig.axes for ln in ax.get_lines()]
            if key in ("fig4", "fig6"):
                marks = [ln for ln in lines if ln.get_marker() in (figures.DSMC_MARK, ".")
                         and np.isfinite(np.asarray(ln.get_ydata(), float)).any()]
                assert marks, key
            else:
                broad = [ln for ln in lines if ln.get_linewidth() == figures.DSMC_STYLE[
                    "linewidth"] and np.isfinite(np.asarray(ln.get_ydata(), float)).sum() > 1]
                assert broad, key
            figures.plt.close(fig)
    finally:
        store.close()


def test_report_splits_every_deviation(quick):
    tmp, _, _ = quick
    out = json.loads((tmp / "out" / "tables.json").read_text())
    verdicts = {v["figure"]: v["verdict"] for v in out["verdicts"]}
    for fig in ("2", "3", "8"):
        assert "closure" in verdicts[fig] and "spatial" in verdicts[fig], verdicts[fig]
        assert re.search(r"spatial ([+-]\d+\.\d ± \d+\.\d %|[+-]\d+\.\d % ± n/a|×\S+ ± \S+)",
                         verdicts[fig]), verdicts[fig]
    assert "closure part" in verdicts["7"] and "spatial part" in verdicts["7"]
    assert "median |closure|" in verdicts["6"] and "DSMC" in verdicts["4"]
    assert "DSMC (N =" in verdicts["9"] and "half of R is held by" in verdicts["9"]
    # the split's numbers: every row of every split table has its three parts as numbers
    for name in ("fig2.split", "fig3.split", "fig7.split", "fig8.split"):
        t = out["tables"][name]
        cols = [t["columns"].index(c) for c in ("EDMD vs theory", "closure: DSMC vs theory",
                                                "spatial: EDMD vs DSMC")]
        assert t["rows"], name
        for row in t["rows"]:  # a row of "T, R" would say that the point has no DSMC run
            assert row[3] in ("T", "R"), (name, row)
            if row[3] == "T":  # R may be n/a: at mu = 0 it stays zero
                assert all(isinstance(row[c], list) for c in cols), (name, row)
            # a standard error is missing (null) exactly where a side has one replica
            n_edmd, n_dsmc = (int(x) for x in re.match(r"(\d+) / (\d+)", row[-1]).groups())
            for c, one in zip(cols, (n_edmd == 1, n_dsmc == 1, n_edmd == 1 or n_dsmc == 1)):
                if isinstance(row[c], list):
                    assert (row[c][1] is None) == one, (name, row)
    spin = out["tables"]["fig9.spinners"]
    assert {r[0].split(" ")[0] for r in spin["rows"]} == {"EDMD", "DSMC"}
    md = (tmp / "out" / "REPRODUCTION.md").read_text()
    assert md.count("closure: DSMC vs theory") >= 4 and "The fast spinners counted" in md
