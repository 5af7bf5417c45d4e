"""Fixtures of the dashboard's browser tests: a real ``roughgas-server`` (tests/support/server.py)
with an API token and a finished small sweep, and headless Chromium (chromium.py).  Without
Debian's chromium and chromium-driver the browser tests are skipped and say so.

Screenshots go to build/ui-screenshots/ (test artifacts, chromium.SCREENSHOTS): NAME-desktop.png
at 1280x800 and NAME-phone.png at 390 px wide, each the whole page.
"""
from __future__ import annotations

from typing import Any

import pytest

from chromium import Browser, browser_paths
from support.server import Server
from support.sweeps import TOKEN, post_sweep, wait_sweep

#: the finished sweep every page shows: three points (one per phase of the paper's theory at
#: eps = 0.9, beta0 = 0.5: mu1 = 0.085, mu2 = 0.162; mu = inf is rough) times two replicas,
#: small and short (a few seconds on two workers), with histograms at three taus
SWEEP = {"label": "browser test", "eps": [0.9], "mu": [0.02, 0.12, "inf"], "beta0": [0.5],
         "n_particles": 250, "tau_max": 40.0, "samples": 20, "equilibration": 10.0,
         "replicas": 2, "seed": 7, "histogram_taus": [1.0, 10.0, 40.0], "histogram_bins": 16}


@pytest.fixture(scope="session")
def ui_server(tmp_path_factory):
    db = tmp_path_factory.mktemp("ui") / "roughgas.db"
    yield from Server(db, workers=2, lease_s=10.0, token=TOKEN).running()


@pytest.fixture(scope="session")
def api(ui_server):
    """An HTTP client of the server, with the token."""
    with ui_server.client() as c:
        yield c


@pytest.fixture(scope="session")
def finished_sweep(api) -> dict[str, Any]:
    """The SWEEP, done: {"sweep": the sweep, "jobs": its jobs (with summaries)}."""
    created = post_sweep(api, SWEEP)
    sweep = wait_sweep(api, created["sweep"]["id"], timeout=120.0)
    jobs = api.get(f"/sweeps/{sweep['id']}/jobs", params={"limit": 500}).json()["items"]
    assert len(jobs) == 6 and all(j["state"] == "done" for j in jobs)
    return {"sweep": sweep, "jobs": jobs}


@pytest.fixture(scope="session")
def browser_session(ui_server):
    found = browser_paths()
    if isinstance(found, str):
        pytest.skip(found)
    browser = Browser(ui_server.url, *found)
    try:
        yield browser
    finally:
        browser.quit()


@pytest.fixture
def browser(browser_session):
    """The session's browser at desktop size, with an empty console and this tab's token set."""
    browser_session.desktop()
    browser_session.driver.get(browser_session.base + "/ui/new")
    browser_session.js("sessionStorage.setItem('roughgas.token', arguments[0])", TOKEN)
    browser_session.console()
    yield browser_session


@pytest.fixture
def no_token(browser):
    browser.js("sessionStorage.removeItem('roughgas.token')")
    return browser

