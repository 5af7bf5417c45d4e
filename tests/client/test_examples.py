"""examples/: the worked example runs against the session's server (its URL through --url, the
token through $ROUGHGAS_API_TOKEN, as a user would), writes its PNG and its Parquet file; the
notebook is valid nbformat with the script's cells."""
from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import nbformat
import pandas as pd

from roughgas.export import read_provenance

from .conftest import TOKEN

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
SCRIPT = EXAMPLES / "sweep_with_error_bars.py"
NOTEBOOK = EXAMPLES / "sweep_with_error_bars.ipynb"


def script_cells() -> list[str]:
    """The script's ``# %% [title]`` sections after the docstring."""
    body = SCRIPT.read_text().split('"""', 2)[2]
    return [c.strip("\n") for c in re.split(r"^# %% \[.+\]\n", body, flags=re.M)[1:]]


def test_example_script_runs_against_a_server(server, tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROUGHGAS_")}
    env.update(ROUGHGAS_API_TOKEN=TOKEN, MPLBACKEND="Agg")
    out = subprocess.run([sys.executable, str(SCRIPT), "--url", server.url, "--out",
                          str(tmp_path)], capture_output=True, text=True, env=env, timeout=600)
    assert out.returncode == 0, out.stderr
    png = tmp_path / "sweep_with_error_bars.png"
    parquet = tmp_path / "sweep_with_error_bars.parquet"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 30_000
    df = pd.read_parquet(parquet)
    assert df.groupby("eps").job_id.nunique().to_dict() == {0.7: 4, 0.8: 4, 0.9: 4}
    prov = read_provenance(parquet)
    assert prov["server"]["url"] == server.url and len(prov["jobs"]) == 12
    assert out.stdout.count("from the consistent theory") == 3
    assert f"wrote {png}" in out.stdout


def test_notebook_is_valid_and_has_the_scripts_cells():
    nb = nbformat.read(str(NOTEBOOK), as_version=4)
    nbformat.validate(nb)
    code = [c.source.strip("\n") for c in nb.cells if c.cell_type == "code"]
    assert code == script_cells() and len(code) == 5
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code")
    doc = ast.get_docstring(ast.parse(SCRIPT.read_text()))
    assert nb.cells[0].cell_type == "markdown" and doc.splitlines()[0] in nb.cells[0].source
