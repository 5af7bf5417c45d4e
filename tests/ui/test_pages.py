"""The dashboard in a real browser (headless Chromium, selenium) against a real server with a
finished sweep (conftest.SWEEP): every page loads without a console error, the sweep's plots hold
the series and points the API's curves imply (and their values), the phase diagram draws each
simulated point in the region the API's summary predicts, the form creates a sweep and shows the
API's 422 message beside the field it names, and the sweeps list follows a sweep live and cancels
it with the token.  Screenshots of every page at desktop and phone width go to
build/ui-screenshots/.
"""
from __future__ import annotations

import math
import re
from typing import Any

import pytest
from selenium.webdriver.common.by import By

from chromium import SCREENSHOTS
from support.server import wait_for
from support.sweeps import LONG, post_sweep

#: uPlot's data and series labels of a registered plot (x first); null values come back as None
PLOT = """const u = window.roughgas.plots[arguments[0]];
return u ? {labels: u.series.map((s) => s.label), data: u.data} : null;"""


def plot(browser, name: str) -> dict[str, Any]:
    found = browser.js(PLOT, name)
    assert found is not None, f"no plot {name}"
    return found


def counts(series: list) -> int:
    return sum(v is not None for v in series)


def close(a: list, b: list, rel: float = 1e-9) -> bool:
    return len(a) == len(b) and all(
        (x is None and y is None) or (x is not None and y is not None
                                      and math.isclose(x, y, rel_tol=rel, abs_tol=1e-300))
        for x, y in zip(a, b))


def shoot(browser, name: str, path: str) -> None:
    """Screenshots of the page at desktop and phone width; at phone width nothing may scroll
    sideways.  The page is reloaded at each width, so its layout is the one a visitor gets."""
    browser.screenshot(SCREENSHOTS / f"{name}-desktop.png")
    browser.phone()
    browser.open(path)
    assert browser.overflow_x() <= 0, f"{name}: the page scrolls sideways at phone width"
    browser.screenshot(SCREENSHOTS / f"{name}-phone.png")
    browser.assert_clean()
    browser.desktop()


def log_samples(curve: dict[str, Any]) -> dict[str, Any]:
    """The curve at its samples with tau > 0 (the first, tau = 0, cannot be on a log axis)."""
    at = [i for i, t in enumerate(curve["tau"]) if t > 0]
    pick = {k: [v[i] for i in at] for k, v in curve["simulation"].items()}
    theory = {n: {k: [v[i] for i in at] for k, v in t.items() if isinstance(v, list)}
              for n, t in curve["theory"].items()}
    return {"tau": [curve["tau"][i] for i in at], "simulation": pick, "theory": theory}


def mean(rows: list[list[float]]) -> list[float]:
    return [sum(col) / len(col) for col in zip(*rows)]


# ------------------------------------------------------------------------- the sweep
def test_sweep_page_plots_every_point_with_its_replicas_and_both_theories(
        browser, api, finished_sweep):
    sweep, jobs = finished_sweep["sweep"], finished_sweep["jobs"]
    path = f"/ui/sweeps/{sweep['id']}"
    browser.open(path)
    browser.assert_clean()
    points = browser.js("return window.roughgas.points")
    assert len(points) == 3 and sorted(len(p["jobs"]) for p in points) == [2, 2, 2]
    assert sorted(j for p in points for j in p["jobs"]) == sorted(j["id"] for j in jobs)
    assert len(browser.driver.find_elements(By.CSS_SELECTOR, "article.point")) == 3
    for k, point in enumerate(points):
        curves = [log_samples(api.get(f"/jobs/{j}/curve").json()) for j in point["jobs"]]
        tau = curves[0]["tau"]
        assert len(tau) == sweep["spec"]["samples"]
        th = curves[0]["theory"]
        for key in ("T", "R"):
            p = plot(browser, f"point-{k}-{key}")
            assert p["labels"] == ["τ = ν √T(0) t", "mean − s.e.", "mean + s.e.",
                                   "simulation (mean of 2)", "paper", "consistent"]
            x, lo, hi, mid, paper, consistent = p["data"]
            assert close(x, tau)
            sim = [c["simulation"][key] for c in curves]
            positive = [v if v > 0 else None for v in mean(sim)]
            assert close(mid, positive), f"point {k} {key}: the mean of the replicas"
            assert all(a is None or a <= m <= b for a, m, b in zip(lo, mid, hi))
            assert counts(mid) == sum(v > 0 for v in mean(sim))
            assert close(paper, th["paper"][key]) and close(consistent, th["consistent"][key])
            assert counts(paper) == counts(consistent) == len(tau)
        ratio = plot(browser, f"point-{k}-RT")
        assert len(ratio["labels"]) == 6 and counts(ratio["data"][4]) == len(tau)
        # the residual against the chosen theory (consistent by default), from one collision
        # per particle on
        residual = plot(browser, f"point-{k}-residual")
        assert residual["labels"][1:] == ["T − s.e.", "T + s.e.", "T", "R − s.e.", "R + s.e.",
                                          "R"]
        cpp = mean([c["simulation"]["collisions_per_particle"] for c in curves])
        late = [i for i, c in enumerate(cpp) if c >= 1]
        assert 0 < len(late) < len(tau)
        T = mean([c["simulation"]["T"] for c in curves])
        expected = [T[i] / th["consistent"]["T"][i] - 1 if i in late else None
                    for i in range(len(tau))]
        assert close(residual["data"][3], expected)
        assert counts(residual["data"][6]) == len(late)
    # the residual follows the theory chosen
    browser.driver.find_element(By.CSS_SELECTOR, "#theory option[value=paper]").click()
    wait_for(lambda: "paper" in browser.js(
        "return document.querySelector('[data-plot=point-0-residual]')"
        ".closest('figure').querySelector('figcaption').textContent"), 5, 0.05, "the redraw")
    curves = [log_samples(api.get(f"/jobs/{j}/curve").json()) for j in points[0]["jobs"]]
    T = mean([c["simulation"]["T"] for c in curves])
    residual = plot(browser, "point-0-residual")["data"][3]
    assert any(r is not None for r in residual)
    assert all(r is None or math.isclose(r, T[i] / curves[0]["theory"]["paper"]["T"][i] - 1,
                                         rel_tol=1e-9) for i, r in enumerate(residual))
    # the measured and predicted phases of every point, as the API's summaries state them
    rows = browser.driver.find_elements(By.CSS_SELECTOR, "#points tbody tr")
    for row, point in zip(rows, points):
        summary = api.get(f"/jobs/{point['jobs'][0]}").json()["summary"]
        text = row.text
        assert summary["theory"]["paper"]["phase"] in text
        words = {"constant_ratio": "constant R/T", "surviving_rotation": "surviving rotation",
                 "undetermined": "undetermined"}
        assert words[summary["measured"]] in text
    browser.assert_clean()
    shoot(browser, "sweep", path)


# ------------------------------------------------------------------------- the phase diagram
@pytest.mark.parametrize("theory", ["paper", "consistent"])
def test_phase_diagram_draws_each_point_in_the_region_the_summary_predicts(
        browser, api, finished_sweep, theory):
    sweep = finished_sweep["sweep"]
    path = f"/ui/phase-diagram?sweep={sweep['id']}&theory={theory}"
    browser.open(path)
    browser.assert_clean()
    drawn = browser.js("return window.roughgas.phasePoints")
    markers = browser.js("return window.roughgas.markers")
    p = plot(browser, "phase")
    x, zero, mu1, mu2, top = p["data"][:5]
    assert p["labels"][2:4] == ["μ1", "μ2"]
    assert len(drawn) == 3
    regions = set()
    for point in drawn:
        ys = p["data"][point["series"]]
        (i,) = [i for i, v in enumerate(ys) if v is not None]
        assert x[i] == point["eps"] == 0.9
        mu = math.inf if point["mu"] == "inf" else point["mu"]
        assert ys[i] == (top[i] if mu == math.inf else mu)
        # the critical lines where the point is drawn are the API's mu1 and mu2 there
        crit = api.get("/theory/critical", params={"eps": x[i], "beta0": 0.5, "q": 0.4,
                                                    "theory": theory}).json()
        assert math.isclose(mu1[i], crit["mu1"]) and math.isclose(mu2[i], crit["mu2"])
        region = "smooth" if ys[i] < mu1[i] else "intermediate" if ys[i] < mu2[i] else "rough"
        regions.add(region)
        for job_id in point["jobs"]:
            summary = api.get(f"/jobs/{job_id}").json()["summary"]
            assert summary["theory"][theory]["phase"] == region, (point, summary["theory"])
            assert summary["measured"] == point["measured"]
        colour = browser.js("const u = window.roughgas.plots.phase; const k = arguments[0];"
                            "return u.series[k].points.fill(u, k)", point["series"])
        assert colour == markers[point["measured"]]
    assert regions == {"smooth", "intermediate", "rough"}
    shoot(browser, f"phase-{theory}", path)


# ------------------------------------------------------------------------- a job
def test_job_page_shows_provenance_summary_and_histograms(browser, api, finished_sweep):
    job = finished_sweep["jobs"][0]
    path = f"/ui/jobs/{job['id']}"
    browser.open(path)
    browser.assert_clean()
    provenance = browser.driver.find_element(By.ID, "provenance").text
    assert job["kernel_version"] in provenance and str(job["seed"]) in provenance
    assert job["identity"] in provenance
    params = browser.driver.find_element(By.ID, "params").text
    assert "n_particles\n250" in params and "tau_max\n40" in params
    assert job["summary"]["theory"]["consistent"]["phase"] in \
        browser.driver.find_element(By.ID, "summary").text
    one = plot(browser, "job-T")
    assert one["labels"][1:] == ["simulation", "paper", "consistent"]
    histograms = [h for h in api.get(f"/jobs/{job['id']}/histograms").json()["histograms"]
                  if h["quantity"] == "ln_w"]
    assert [h["tau"] for h in histograms] == [1.0, 10.0, 40.0]
    p = plot(browser, "histogram-ln_w")
    assert p["labels"][1:] == ["τ 1", "τ 10", "τ 40"]
    for h, series in zip(histograms, p["data"][1:]):
        assert counts(series) == sum(c > 0 for c in h["counts"]) > 0
        density = [c / (sum(h["counts"]) * (b - a)) for c, a, b in
                   zip(h["counts"], h["edges"], h["edges"][1:]) if c > 0]
        assert close([v for v in series if v is not None], density)
    shoot(browser, "job", path)


def split_cells(browser) -> dict[tuple[str, str], list[float]]:
    """The job page's split table: (theory, quantity) -> the numbers of its cells (each part's
    value at the end and its largest |value|, then the DSMC noise), None for a dash."""
    out = {}
    for row in browser.driver.find_elements(By.CSS_SELECTOR, "#boltzmann tbody tr"):
        cells = [c.text for c in row.find_elements(By.TAG_NAME, "td")]
        tokens = re.findall(r"-?[\d.]+(?:e-?\d+)?|–", " ".join(cells[2:]))
        out[cells[0], cells[1]] = [None if x == "–" else float(x) for x in tokens]
    return out


@pytest.fixture(scope="module")
def both_methods(api) -> dict[str, Any]:
    """A point run by both methods, two replicas each, done: POST /sweeps' answer (job_ids: the
    two event-driven jobs, then the two DSMC jobs)."""
    created = post_sweep(api, {"label": "both methods", "eps": [0.8], "mu": [0.3],
                               "beta0": [0.5], "method": ["edmd", "dsmc"], "n_particles": 400,
                               "tau_max": 40.0, "samples": 20, "equilibration": 10.0,
                               "replicas": 2, "seed": 17})
    wait_for(lambda: api.get(f"/sweeps/{created['sweep']['id']}").json()["state"] == "done",
             120, what="the sweep done")
    return created


def positive_at_log_samples(block: dict[str, Any], key: str) -> list[float | None]:
    """A block's ``key`` as a log-log plot holds it: at tau > 0, null where it is not > 0."""
    return [v if v and v > 0 else None for t, v in zip(block["tau"], block[key]) if t > 0]


#: the URLs of the curves the page fetched (the Resource Timing entries of its fetches)
CURVE_FETCHES = r"""return performance.getEntriesByType("resource").map((e) => e.name)
  .filter((u) => /\/jobs\/\d+\/curve/.test(u));"""


def test_sweep_page_draws_the_boltzmann_reference_asked_for_once_a_point(
        browser, api, both_methods):
    """The sweep of both methods: the event-driven point's T and R plots have the "Boltzmann
    (DSMC)" series with the values of its curves' boltzmann block (the same for both replicas)
    and the legend names it; the DSMC point's have none.  The page fetched the block with one
    curve, the event-driven point's first; the other three curves came with boltzmann=false."""
    edmd, dsmc = both_methods["job_ids"][:2], both_methods["job_ids"][2:]
    path = f"/ui/sweeps/{both_methods['sweep']['id']}"
    browser.open(path)
    browser.assert_clean()
    points = browser.js("return window.roughgas.points")
    assert [p["jobs"] for p in points] == [edmd, dsmc]
    block = api.get(f"/jobs/{edmd[0]}/curve").json()["boltzmann"]
    assert block["job_ids"] == dsmc
    assert block["T"] == api.get(f"/jobs/{edmd[1]}/curve").json()["boltzmann"]["T"]
    for key in ("T", "R"):
        p = plot(browser, f"point-0-{key}")
        assert p["labels"][-2:] == ["consistent", "Boltzmann (DSMC)"]
        assert close(p["data"][-1], positive_at_log_samples(block, key))
        assert plot(browser, f"point-1-{key}")["labels"][-1] == "consistent"
    legends = browser.driver.find_elements(By.CSS_SELECTOR, "article.point")
    assert ["Boltzmann level (DSMC)" in a.text for a in legends] == [True, False]
    fetched = browser.js(CURVE_FETCHES)
    root = browser.base
    assert sorted(fetched) == sorted([f"{root}/jobs/{edmd[0]}/curve"] + [
        f"{root}/jobs/{j}/curve?boltzmann=false" for j in (edmd[1], *dsmc)])
    shoot(browser, "sweep-boltzmann", path)


def test_job_page_draws_the_boltzmann_reference(browser, api, both_methods):
    """An event-driven job with done DSMC jobs of its collision rule: the job page's plots
    have the "Boltzmann (DSMC)" series, the values of the curve's boltzmann block, and the
    legend names it; its split table holds the block's split (for T and R against both
    theories: total, closure and spatial at the end and at most, and the DSMC noise) and links
    the DSMC jobs."""
    edmd = both_methods["job_ids"][0]
    block = api.get(f"/jobs/{edmd}/curve").json()["boltzmann"]
    assert block["job_ids"] == both_methods["job_ids"][2:]
    path = f"/ui/jobs/{edmd}"
    browser.open(path)
    browser.assert_clean()
    one = plot(browser, "job-T")
    assert one["labels"][1:] == ["simulation", "paper", "consistent", "Boltzmann (DSMC)"]
    assert close(one["data"][-1], positive_at_log_samples(block, "T"))
    assert "Boltzmann level (DSMC)" in browser.driver.find_element(By.ID, "figures").text
    split, table = block["split"], split_cells(browser)
    assert sorted(table) == [(n, q) for n in ("consistent", "paper") for q in ("R", "T")]
    for (name, q), numbers in table.items():
        parts = split["theory"][name][q]
        want = [parts[k][m] for k in ("total", "closure", "spatial") for m in ("final", "max_abs")]
        assert close(numbers, want + [split["spatial"][q]["reference_se_final"]], rel=6e-3)
    links = browser.driver.find_elements(By.CSS_SELECTOR, "#boltzmann a.job")
    assert [a.text for a in links] == [f"#{i}" for i in block["job_ids"]]
    shoot(browser, "job-boltzmann", path)


def test_job_page_queues_the_boltzmann_reference_of_a_job_without_one(browser, api):
    """An event-driven job with no DSMC job of its collision rule: the job page says so and its
    button queues the reference (POST /jobs/{id}/boltzmann), then links the new sweep."""
    created = post_sweep(api, {"label": "no reference yet", "eps": [0.7], "mu": [0.05],
                               "beta0": [0.3], "n_particles": 200, "tau_max": 5.0,
                               "samples": 5, "equilibration": 5.0, "seed": 23})
    wait_for(lambda: api.get(f"/sweeps/{created['sweep']['id']}").json()["state"] == "done",
             120, what="the sweep done")
    job = created["job_ids"][0]
    path = f"/ui/jobs/{job}"
    browser.open(path)
    browser.assert_clean()
    box = browser.driver.find_element(By.ID, "boltzmann")
    assert "No done DSMC job of this collision rule" in box.text
    box.find_element(By.TAG_NAME, "button").click()
    wait_for(lambda: "Queued as sweep" in box.text, 20, 0.05, "the queued sweep")
    sweep_id = int(re.search(r"sweep (\d+)", box.text).group(1))
    sweep = api.get(f"/sweeps/{sweep_id}").json()
    try:
        assert sweep["label"] == f"Boltzmann (DSMC) reference of job {job}"
        assert box.find_element(By.TAG_NAME, "a").get_attribute("href").endswith(
            f"/ui/sweeps/{sweep_id}")
        shoot(browser, "job-boltzmann-queued", path)
    finally:
        api.post(f"/sweeps/{sweep_id}/cancel")


# ------------------------------------------------------------------------- the form
def fill(browser, values: dict[str, str]) -> None:
    for name, value in values.items():
        box = browser.driver.find_element(By.ID, f"f-{name}")
        box.clear()
        box.send_keys(value)


FORM = {"label": "from the form", "eps": "0.9, 0.8", "mu": "0.3", "n_particles": "200",
        "tau_max": "20", "samples": "10", "equilibration": "10", "seed": "11"}


def test_form_has_a_field_for_every_parameter_of_the_schema(browser, api):
    browser.open("/ui/new")
    schema = api.get("/openapi.json").json()["components"]["schemas"]["SweepRequest"]
    names = browser.js("return [...document.querySelectorAll('.field')]"
                       ".map((f) => f.dataset.field)")
    assert names == list(schema["properties"])
    browser.assert_clean()


def test_form_creates_a_sweep(browser, api):
    browser.open("/ui/new")
    fill(browser, FORM)
    browser.driver.find_element(By.ID, "submit").click()
    wait_for(lambda: re.search(r"/ui/sweeps/(\d+)$", browser.driver.current_url), 20, 0.05,
             "the new sweep's page")
    sweep_id = int(browser.driver.current_url.rsplit("/", 1)[1])
    spec = api.get(f"/sweeps/{sweep_id}").json()["spec"]
    assert spec["label"] == "from the form" and spec["eps"] == [0.9, 0.8]
    assert spec["mu"] == [0.3] and spec["n_particles"] == 200 and spec["tau_max"] == 20.0
    assert spec["seed"] == 11 and spec["beta0"] == [0.44]  # the schema's default, as shown
    browser.wait_ready()
    browser.assert_clean()


def test_form_shows_the_api_message_beside_the_field(browser, api):
    browser.open("/ui/new")
    fill(browser, dict(FORM, eps="0.9, 1.5"))
    browser.driver.find_element(By.ID, "submit").click()
    error = browser.driver.find_element(By.ID, "err-eps")
    wait_for(error.is_displayed, 10, 0.05, "the message beside eps")
    # the message the API gives for the same value
    body = {"label": "from the form", "eps": [0.9, 1.5], "mu": [0.3]}
    detail = api.post("/sweeps", json=body).json()["detail"]
    (problem,) = [d for d in detail if d["field"] == "eps"]
    assert problem["msg"] in error.text and problem["allowed"] in error.text
    shown = browser.js("return [...document.querySelectorAll('.field-error')]"
                       ".filter((e) => !e.hidden).map((e) => e.id)")
    assert shown == ["err-eps"]
    assert "/ui/new" in browser.driver.current_url
    browser.assert_clean(allowed_network=("/sweeps - Failed to load resource: the server "
                                          "responded with a status of 422",))
    browser.screenshot(SCREENSHOTS / "new-invalid-desktop.png")
    shoot(browser, "new", "/ui/new")


def test_form_without_the_token_says_the_server_needs_one(no_token, api):
    browser = no_token
    browser.open("/ui/new")
    browser.driver.find_element(By.ID, "submit").click()
    banner = browser.driver.find_element(By.ID, "form-error")
    wait_for(banner.is_displayed, 10, 0.05, "the form's message")
    assert "token" in banner.text and "Bearer" in banner.text
    browser.assert_clean(allowed_network=("status of 401",))


# ------------------------------------------------------------------------- the sweeps
def test_sweeps_list_follows_a_new_sweep_live_and_cancels_it_with_the_token(
        browser, api, finished_sweep):
    browser.open("/ui/")
    row = f"tr[data-sweep='{finished_sweep['sweep']['id']}']"
    done = browser.driver.find_element(By.CSS_SELECTOR, row).text
    assert "done" in done and "6 of 6 jobs" in done and "100 %" in done
    browser.js("window.notReloaded = true")
    # a sweep posted elsewhere appears, running, without a reload (LONG never ends here)
    long = post_sweep(api, dict(LONG, tau_max=1e9, label="long"))["sweep"]
    row = f"tr[data-sweep='{long['id']}']"
    wait_for(lambda: browser.driver.find_elements(By.CSS_SELECTOR, row + "[data-state=running]"),
             20, 0.1, "the new sweep running in the list")
    assert browser.js("return window.notReloaded") is True
    browser.screenshot(SCREENSHOTS / "sweeps-running-desktop.png")
    browser.driver.find_element(By.CSS_SELECTOR, row + " button.danger").click()
    browser.driver.switch_to.alert.accept()
    wait_for(lambda: api.get(f"/sweeps/{long['id']}").json()["state"] == "cancelled", 20, 0.1,
             "the sweep cancelled")
    wait_for(lambda: browser.driver.find_elements(By.CSS_SELECTOR,
                                                  row + "[data-state=cancelled]"),
             10, 0.1, "the list showing it cancelled")
    assert browser.js("return window.notReloaded") is True
    browser.assert_clean()
    shoot(browser, "sweeps", "/ui/")


def test_cancel_without_the_token_says_the_server_needs_one(no_token, api):
    browser = no_token
    long = post_sweep(api, dict(LONG, tau_max=1e9, label="long, kept"))["sweep"]
    try:
        browser.open("/ui/")
        button = f"tr[data-sweep='{long['id']}'] button.danger"
        wait_for(lambda: browser.driver.find_elements(By.CSS_SELECTOR, button), 10, 0.1,
                 "the cancel button")
        browser.driver.find_element(By.CSS_SELECTOR, button).click()
        browser.driver.switch_to.alert.accept()
        banner = browser.driver.find_element(By.ID, "error")
        wait_for(banner.is_displayed, 10, 0.05, "the message")
        assert "token" in banner.text
        assert api.get(f"/sweeps/{long['id']}").json()["state"] in ("queued", "running")
        assert [e for e in browser.console() if "status of 401" not in e["message"]] == []
    finally:
        assert api.post(f"/sweeps/{long['id']}/cancel").status_code == 200


def test_root_redirects_to_the_dashboard(api):
    r = api.get("/", follow_redirects=False)
    assert r.status_code in (302, 307) and r.headers["location"].endswith("/ui/")
    assert "/ui/" not in "".join(api.get("/openapi.json").json()["paths"])
