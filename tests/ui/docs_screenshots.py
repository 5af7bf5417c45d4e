"""The README's pictures of the dashboard (docs/ui/*.png): a server on a temporary database runs
two small sweeps, and headless Chromium photographs the sweep page and the phase diagram at
1280 px wide.  Not a test (make test does not run it); rerun it when the pages change:

    .venv/bin/python tests/ui/docs_screenshots.py
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent)]

from chromium import Browser, browser_paths  # noqa: E402
from support.server import Server  # noqa: E402
from support.sweeps import post_sweep, wait_sweep  # noqa: E402

DOCS = HERE.parents[1] / "docs" / "ui"
#: soda-lime glass (the paper's figure 2) beside nearly smooth spheres, three replicas each
CURVES = {"label": "soda-lime glass beside nearly smooth spheres", "eps": [0.97],
          "mu": [0.092, 0.02], "beta0": [0.44], "n_particles": 1000, "tau_max": 3000.0,
          "samples": 60, "replicas": 3, "equilibration": 50.0, "seed": 3,
          "histogram_taus": [10.0, 300.0, 3000.0], "histogram_bins": 40}
#: a grid across the three phases of beta0 = 0.5
PHASES = {"label": "across the phase diagram", "eps": [0.5, 0.7, 0.9],
          "mu": [0.02, 0.15, 0.4, "inf"], "beta0": [0.5], "n_particles": 500,
          "tau_max": 300.0, "samples": 40, "equilibration": 20.0, "seed": 5}


def main() -> int:
    found = browser_paths()
    if isinstance(found, str):
        print(found, file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        server = Server(Path(tmp) / "docs.db", workers=2).start()
        try:
            with server.client() as api:
                ids = [post_sweep(api, body)["sweep"]["id"] for body in (CURVES, PHASES)]
                for sweep_id in ids:
                    wait_sweep(api, sweep_id, timeout=1800.0)
            browser = Browser(server.url, *found)
            try:
                browser.desktop()
                browser.open(f"/ui/sweeps/{ids[0]}")
                browser.assert_clean()
                print(browser.screenshot(DOCS / "sweep.png", height=1250))
                browser.open(f"/ui/phase-diagram?sweep={ids[1]}&theory=consistent")
                browser.assert_clean()
                print(browser.screenshot(DOCS / "phase-diagram.png"))
            finally:
                browser.quit()
        finally:
            server.stop(timeout=20.0)
            server.kill_group()
    return 0


if __name__ == "__main__":
    sys.exit(main())
