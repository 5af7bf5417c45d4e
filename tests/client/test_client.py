"""The Python client against a real server (session fixture: uvicorn + 2 workers): submit, wait
with a progress bar, results as numpy arrays, DataFrame, plots, theory calls, cancel, look-ups,
and an injected httpx client.  No mocks."""
from __future__ import annotations

import math
import sys
import warnings

import httpx
import numpy as np
import pytest

import roughgas
from roughgas.models import JobOut, JobPage, SweepOut, SweepPage

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def tour(server):
    """A finished sweep of 8 jobs: eps {0.9, 0.7} x mu {0.2, inf} x beta0 0.5 x 2 replicas,
    with histograms at tau 1 and 50."""
    from .conftest import SMALL, TOKEN
    with roughgas.Client(server.url, token=TOKEN) as c:
        sweep = c.submit(eps=[0.9, 0.7], mu=[0.2, "inf"], beta0=0.5, replicas=2, seed=11,
                         histogram_taus=[1.0, 50.0], label="client tour", **SMALL)
        assert (sweep.jobs_new, sweep.jobs_reused) == (8, 0)
        sweep.wait(progress=False, timeout=120)
        yield sweep


def test_health_and_context_manager(server):
    with roughgas.Client(server.url) as c:
        h = c.health()
        assert h.status == "ok" and h.workers_alive == 2 and len(h.workers) == 2
        assert repr(c) == f"<roughgas.Client {server.url}>"
    assert c._http.is_closed


def test_url_and_token_from_environment(server, monkeypatch):
    monkeypatch.setenv("ROUGHGAS_URL", server.url + "/")
    monkeypatch.setenv("ROUGHGAS_API_TOKEN", "from-env")
    c = roughgas.Client()
    assert c.url == server.url and c.token == "from-env"
    c.close()
    with roughgas.Client(token="given") as c2:
        assert c2.token == "given"


def test_submit_returns_sweep_and_reuses_jobs(tour, client, small):
    assert isinstance(tour, roughgas.Sweep) and isinstance(tour.id, int)
    assert tour.state == "done" and tour.finished and tour.n_jobs == 8
    assert tour.counts["done"] == 8 and tour.progress == 1.0 and tour.label == "client tour"
    assert tour.status.spec["mu"] == [0.2, "inf"] and len(tour.job_ids) == 8
    # the same grid again: every job is reused, none rerun
    again = client.submit(eps=[0.9, 0.7], mu=[0.2, math.inf], beta0=[0.5], replicas=2, seed=11,
                          histogram_taus=[1.0, 50.0], **small)
    assert (again.jobs_new, again.jobs_reused) == (0, 8)
    assert sorted(again.job_ids) == sorted(tour.job_ids) and again.id != tour.id
    # scalars, numpy arrays and numpy scalars where lists belong; "inf" and math.inf alike
    one = client.submit(eps=np.array([0.9]), mu=np.float64(0.2), beta0=np.float32(0.5),
                        seed=11, histogram_taus=np.array([1.0, 50.0]), **small)
    assert (one.jobs_new, one.jobs_reused) == (0, 1)  # replica 0 of the tour's first point
    assert one.status.spec["eps"] == [0.9] and one.status.spec["mu"] == [0.2]
    inf = client.submit(eps=0.7, mu="inf", beta0=0.5, seed=11, histogram_taus=[1.0, 50.0],
                        **small)
    assert inf.jobs_reused == 1 and inf.status.spec["mu"] == ["inf"]


def test_wait_shows_progress_over_jobs_and_simulated_time(client, capsys):
    # two jobs of a few seconds each (elastic, smooth: they do not cool), polled every second
    sweep = client.submit(eps=1.0, mu=0.0, beta0=0.5, n_particles=2000, tau_max=4000.0,
                          samples=20, equilibration=5.0, replicas=2, seed=41)
    assert sweep.wait(progress=True, timeout=120) is sweep
    err = capsys.readouterr().err
    assert sweep.state == "done"
    assert f"sweep {sweep.id}" in err and "2.0/2 jobs" in err
    assert "done 2, running 0, queued 0" in err
    assert "of 4000" in err  # the simulated time of a running job was shown
    fractions = {float(x.split("/")[0]) for x in err.split() if x.endswith("/2")}
    assert any(0.0 < f < 2.0 for f in fractions), err  # fractional progress of running jobs


def test_wait_without_tqdm_prints_lines(client, small, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "tqdm", None)
    monkeypatch.setitem(sys.modules, "tqdm.auto", None)
    sweep = client.submit(eps=0.8, mu=0.3, beta0=0.4, seed=42, **small)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sweep.wait(progress=True, timeout=60)
    assert any("roughgas[progress]" in str(w.message) for w in caught)
    assert f"sweep {sweep.id}: 1.0/1 jobs, done 1" in capsys.readouterr().err


def test_results_are_numpy_arrays(tour):
    results = tour.results()
    assert len(results) == 8 and all(isinstance(r, roughgas.Result) for r in results)
    assert [r.id for r in results] == sorted(r.id for r in results)
    for r in results:
        assert r.ok and r.state == "done" and r.error is None
        tau, T, R = r.tau, r.T, r.R
        for a in (tau, T, R):
            # tau = 0 and the 24 samples
            assert isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == (25,)
        assert tau[0] == 0.0 and np.all(np.diff(tau) > 0) and tau[-1] == 50.0
        assert T[0] == pytest.approx(1.0) and np.all(T > 0) and T[-1] < 0.5
        assert np.all(R >= 0) and R[0] == 0.0 and R.max() > 0
        # the summary agrees with the arrays
        assert r.summary["final"]["T"] == pytest.approx(T[-1])
        assert r.summary["final"]["R"] == pytest.approx(R[-1])
        assert r.params["eps"] in (0.9, 0.7) and r.params["beta0"] == 0.5
        assert r.params["mu"] in (0.2, math.inf) and r.params["n_particles"] == 300
        assert r.column("collisions_per_particle")[-1] > 1.0
        for name in ("paper", "consistent"):
            th = r.theory(name)
            assert th.theory == name and np.array_equal(th.tau, tau)
            assert th.T.shape == th.R.shape == tau.shape and th.T.dtype == np.float64
            assert th.T[0] == pytest.approx(1.0) and th.R[0] == 0.0
            assert r.summary["theory"][name]["final_T"] == pytest.approx(th.T[-1])
    with pytest.raises(ValueError):
        results[0].theory("neither")
    # rough spheres (mu = inf) never slide
    assert all(r.summary["counts"]["sliding"] == 0 for r in results
               if r.params["mu"] == math.inf)


def test_histograms_are_numpy(tour):
    r = tour.results()[0]
    hs = r.histograms
    assert sorted((h.tau, h.quantity) for h in hs) == [(1.0, "ln_w"), (1.0, "v"),
                                                      (50.0, "ln_w"), (50.0, "v")]
    for h in hs:
        assert isinstance(h.edges, np.ndarray) and isinstance(h.counts, np.ndarray)
        assert h.edges.size == h.counts.size + 1 == 51 and np.all(np.diff(h.edges) > 0)
        assert h.centers.shape == h.counts.shape
        assert h.counts.sum() + h.excluded == 300  # every particle, counted or excluded
    assert r.histograms is hs  # cached


def test_as_completed_yields_every_job(client, small):
    sweep = client.submit(eps=[0.6, 0.8], mu=0.1, beta0=[0.0, 0.3], seed=21, **small)
    seen = []
    for r in sweep.as_completed(timeout=120):
        assert isinstance(r, roughgas.Result) and r.ok
        assert r.T.shape == r.tau.shape  # usable as it arrives
        seen.append(r.id)
    assert sorted(seen) == sorted(sweep.job_ids) and len(set(seen)) == 4
    assert sweep.finished and sweep.state == "done"


def test_to_dataframe(tour):
    pd = pytest.importorskip("pandas")
    df = tour.to_dataframe()
    assert isinstance(df, pd.DataFrame) and len(df) == 8 and df.index.name == "job_id"
    assert sorted(df.index) == sorted(tour.job_ids)
    for col in ("state", "seed", "eps", "mu", "beta0", "n_particles", "final.T", "final.R",
                "measured", "theory.paper.phase", "theory.consistent.final_T"):
        assert col in df.columns, col
    assert (df["state"] == "done").all() and np.isinf(df["mu"]).sum() == 4
    assert df["mu"].dtype == np.float64 and df["final.T"].dtype == np.float64
    for r in tour.results():
        assert df.loc[r.id, "final.T"] == pytest.approx(r.T[-1])
    assert df.groupby("eps")["final.T"].mean().size == 2


def test_to_dataframe_names_the_extra_without_pandas(tour, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match=r"roughgas\[pandas\]"):
        tour.to_dataframe()
    rows = tour.table()  # the same rows without pandas
    assert len(rows) == 8 and all("final.T" in row for row in rows)


def test_plot_to_png(tour, tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    r = next(r for r in tour.results() if r.params["mu"] == 0.2)
    ax = r.plot()
    try:
        assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert labels == ["T simulation", "R simulation", "T theory (paper)", "R theory (paper)",
                          "T theory (consistent)", "R theory (consistent)"]
        assert "job" in ax.get_title() and ax.get_xlabel() and ax.get_ylabel()
        sim_T = ax.get_lines()[0]
        ok = (r.tau > 0) & (r.T > 0)
        assert np.allclose(sim_T.get_ydata(), r.T[ok]) and np.allclose(sim_T.get_xdata(),
                                                                       r.tau[ok])
        path = tmp_path / "fig.png"
        ax.figure.savefig(path)
        data = path.read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 10_000
    finally:
        plt.close("all")
    # onto a given Axes, and without pyplot at all
    from matplotlib.figure import Figure
    fig = Figure()
    given = fig.add_subplot()
    assert r.plot(ax=given, theories=("consistent",)) is given
    assert len(given.get_lines()) == 4
    from roughgas.plotting import save_plot
    out = save_plot(r, str(tmp_path / "fig.svg"))
    assert (tmp_path / "fig.svg").read_text().lstrip().startswith("<?xml") and out.endswith("svg")


def test_theory_calls(client, tour):
    assert client.theory.critical(0.9, 0.5).theory == "consistent"  # the default (issue 14)
    c = client.theory.critical(0.9, 0.5, theory="paper")
    assert isinstance(c, roughgas.Critical) and c.theory == "paper"
    assert 0.0 < c.mu1 < c.mu2 and (c.eps, c.beta0, c.q) == (0.9, 0.5, 0.4)
    cc = client.theory.critical(eps=0.9, beta0=0.5, theory="consistent")
    assert cc.theory == "consistent" and cc.mu1 != c.mu1

    mid = client.theory.asymptote(0.9, (c.mu1 + c.mu2) / 2, 0.5, theory="paper")
    assert isinstance(mid, roughgas.Asymptote) and mid.phase == "intermediate"
    assert (mid.mu1, mid.mu2) == (c.mu1, c.mu2) and isinstance(mid.zeros, np.ndarray)
    assert mid.ratio == pytest.approx(mid.zeros[0]) and mid.reached == "constant_ratio"
    low = client.theory.asymptote(0.9, c.mu1 / 2, 0.5, theory="paper")
    assert low.phase == "smooth" and low.ratio is None and low.reached == "surviving_rotation"
    rough = client.theory.asymptote(0.9, math.inf, 0.5, theory="paper")
    assert rough.phase == "rough" and rough.ratio > 0
    assert client.theory.asymptote(0.9, "inf", 0.5, theory="paper") == rough

    tc = client.theory.curve(0.9, 0.2, 0.5, tau_min=0.01, tau_max=50.0, n=7, theory="paper")
    assert isinstance(tc, roughgas.TheoryCurve) and len(tc) == 7 and tc.T.dtype == np.float64
    assert tc.tau[0] == pytest.approx(0.01) and tc.tau[-1] == pytest.approx(50.0)
    assert np.allclose(np.diff(np.log(tc.tau)), np.log(5000.0) / 6)
    assert np.all(np.diff(tc.T) < 0) and tc.ratio.shape == (7,)
    # the same theory as the job's, which the server put on the job's own tau grid
    r = next(r for r in tour.results() if r.params["eps"] == 0.9 and r.params["mu"] == 0.2)
    assert tc.T[-1] == pytest.approx(r.theory("paper").T[-1], rel=1e-6)
    assert tc.R[-1] == pytest.approx(r.theory("paper").R[-1], rel=1e-6)

    d = client.theory.phase_diagram(0.5, eps_min=0.5, eps_max=0.9, eps_points=5, theory="paper")
    assert isinstance(d, roughgas.PhaseDiagram) and d.beta0 == 0.5
    assert d.eps.shape == d.mu1.shape == d.mu2.shape == (5,) and np.all(d.mu1 <= d.mu2)
    assert d.eps[-1] == pytest.approx(0.9) and d.mu1[-1] == pytest.approx(c.mu1)


def test_cancel_and_wait_timeout(client, long_params, waiter):
    sweep = client.submit(replicas=2, seed=61, **long_params)
    assert sweep.jobs_new == 2
    waiter(lambda: sweep.refresh().counts.running >= 1, 30, 0.1, "a running job")
    with pytest.raises(roughgas.TimeoutError) as info:
        sweep.wait(progress=False, timeout=0.5)
    assert isinstance(info.value, TimeoutError) and "not finished" in str(info.value)
    status = sweep.cancel()
    assert isinstance(status, SweepOut) and status.cancelled and sweep.state == "cancelled"
    assert sweep.wait(progress=False, timeout=30).finished
    waiter(lambda: all(j.state == "cancelled" for j in sweep.jobs()), 30, 0.1,
           "the jobs cancelled")
    assert sweep.results() == []
    gone = list(sweep.as_completed(timeout=10, include_failed=True))
    assert len(gone) == 2 and not any(r.ok for r in gone)
    assert all(r.state == "cancelled" and "cancelled" in r.error for r in gone)
    with pytest.raises(roughgas.ConflictError):
        gone[0].T  # a cancelled job has no curve


def test_cancel_one_job(client, long_params, waiter):
    sweep = client.submit(seed=62, **long_params)
    job = client.cancel_job(sweep.job_ids[0])
    assert isinstance(job, JobOut) and job.state == "cancelled"
    waiter(lambda: sweep.refresh().counts.cancelled == 1, 30, 0.1, "the job cancelled")


def test_lookups(client, tour):
    s = client.sweep(tour.id)
    assert isinstance(s, roughgas.Sweep) and s.id == tour.id and s.state == "done"
    assert s.jobs_new is None and "8/8 done" in repr(s)
    every = client.sweeps()
    assert tour.id in [x.id for x in every] and all(isinstance(x, roughgas.Sweep) for x in every)
    assert [x.id for x in client.sweeps(limit=2)] == [x.id for x in every[:2]]
    assert all(x.state == "done" for x in client.sweeps(state="done"))
    assert [x.id for x in client.sweeps(limit=1, offset=1)] == [every[1].id]
    jobs = s.jobs()
    assert len(jobs) == 8 and all(isinstance(j, JobOut) for j in jobs)
    assert len(s.jobs(state="done")) == 8 and s.jobs(state="queued") == []
    job = client.job(jobs[0].id)
    assert job.id == jobs[0].id and job.state == "done" and tour.id in job.sweep_ids
    r = client.result(job.id)
    assert np.array_equal(r.T, tour.results()[0].T) and "done" in repr(r)
    assert r.refresh() is r and r.job.id == job.id
    text = client.curve_csv(job.id)
    assert text.splitlines()[0].startswith("tau,T,R,") and len(text.splitlines()) == 26


def test_one_paginator_serves_every_listing(server, client, small):
    """Client.pages: a generator over pages of {items, total, limit, offset}, one request per
    page (read lazily), from an offset, up to a limit, with filters; sweeps() and jobs() go
    through it."""
    sweep = client.submit(eps=[0.55, 0.65, 0.75, 0.85, 0.95], mu=0.1, beta0=0.4, seed=93,
                          label="paged", **small)
    path = f"/sweeps/{sweep.id}/jobs"
    whole = next(client.pages(path, JobPage))
    assert whole.total == 5 and len(whole.items) == 5
    ids = [j.id for j in whole.items]
    assert sorted(ids) == sorted(sweep.job_ids)
    sent: list[dict] = []
    http = httpx.Client(event_hooks={"request": [lambda r: sent.append(dict(r.url.params))]})
    with roughgas.Client(server.url, http_client=http) as counted:
        pages = counted.pages(path, JobPage, page_size=2)
        first = next(pages)
        assert len(sent) == 1  # nothing is read before it is asked for
        rest = list(pages)
    http.close()
    got = [first, *rest]
    assert [len(p.items) for p in got] == [2, 2, 1] and [p.offset for p in got] == [0, 2, 4]
    assert all(p.total == 5 and p.limit == 2 and isinstance(p, JobPage) for p in got)
    assert [j.id for p in got for j in p.items] == ids and len(sent) == 3
    # from an offset, up to a limit, across pages
    assert [j.id for j in client.items(path, JobPage, offset=1, limit=3, page_size=2)] == \
        ids[1:4]
    assert [len(p.items) for p in client.pages(path, JobPage, offset=1, limit=3,
                                               page_size=2)] == [2, 1]
    # a filter that matches nothing: one empty page
    empty = list(client.pages(path, JobPage, params={"state": "failed"}))
    assert len(empty) == 1 and empty[0].items == [] and empty[0].total == 0
    # the sweeps listing, paged, is what sweeps() returns; a sweep's jobs are its listing
    paged = [s.id for s in client.items("/sweeps", SweepPage, page_size=3)]
    assert paged == [s.id for s in client.sweeps()] and sweep.id in paged
    assert len(list(client.pages("/sweeps", SweepPage, page_size=3))) == -(-len(paged) // 3)
    assert [j.id for j in sweep.jobs()] == ids


def test_injected_http_client(server):
    sent: list[str] = []
    http = httpx.Client(timeout=10.0,
                        event_hooks={"request": [lambda req: sent.append(req.url.path)]})
    with roughgas.Client(server.url, http_client=http) as c:
        assert c.health().workers_alive == 2
        assert c.theory.critical(0.9, 0.5).mu1 > 0
    assert sent == ["/health", "/theory/critical"]
    assert not http.is_closed  # an injected client is the caller's to close
    http.close()


# ------------------------------------------------------------------------- the job search
def _expected(tour, keep) -> list[int]:
    """The ids of the tour's jobs whose parameters satisfy ``keep``, in id order."""
    return sorted(r.id for r in tour.results() if keep(r.params))


def test_find_jobs_filters_the_store_lazily(server, client, tour):
    """Client.find_jobs: GET /jobs with the filters, one page per request as the iteration
    goes, each job a Result that has its curve, its long format and its plot."""
    sent: list[dict] = []
    http = httpx.Client(event_hooks={"request": [lambda r: sent.append(dict(r.url.params))]})
    with roughgas.Client(server.url, http_client=http) as counted:
        found = counted.find_jobs(sweep=tour.id, page_size=3)
        assert sent == []  # nothing is read before it is asked for
        first = next(found)
        assert len(sent) == 1 and sent[0]["sweep"] == str(tour.id)
        rest = list(found)
    http.close()
    assert [first.id, *(r.id for r in rest)] == sorted(tour.job_ids) and len(sent) == 3
    assert [p["offset"] for p in sent] == ["0", "3", "6"]
    # exact values, ranges, mu = inf, states, lists, across the whole store
    got = list(client.find_jobs(sweep=tour.id, eps=0.9, mu_min=0.1, state="done"))
    assert all(isinstance(r, roughgas.Result) and r.ok for r in got)
    assert [r.id for r in got] == _expected(tour, lambda p: p["eps"] == 0.9) and len(got) == 4
    assert [r.id for r in client.find_jobs(sweep=tour.id, mu=math.inf)] == \
        _expected(tour, lambda p: p["mu"] == math.inf)
    assert [r.id for r in client.find_jobs(sweep=tour.id, mu_max=0.2, eps=[0.7, 0.5])] == \
        _expected(tour, lambda p: p["mu"] == 0.2 and p["eps"] == 0.7)
    assert [r.id for r in client.find_jobs(sweep=tour.id, state=["failed", "queued"])] == []
    # without the sweep filter: every job of the store with these parameters (the tour's,
    # and those of other sweeps with the same parameters, the same jobs)
    store = [r.id for r in client.find_jobs(eps=0.7, mu="inf", beta0=0.5, n_particles=300,
                                            histogram_taus=[1.0, 50.0])]
    assert set(_expected(tour, lambda p: p["eps"] == 0.7 and p["mu"] == math.inf)) <= set(store)
    assert all(client.job(i).params["histogram_taus"] == [1.0, 50.0] for i in store)
    # sorted by a parameter, then by id; a limit and an offset across pages
    by_eps = list(client.find_jobs(sweep=tour.id, sort="-eps"))
    assert [(r.params["eps"], r.id) for r in by_eps] == sorted(
        ((r.params["eps"], r.id) for r in by_eps), reverse=True)
    assert [r.id for r in client.find_jobs(sweep=tour.id, offset=2, limit=3, page_size=2)] == \
        sorted(tour.job_ids)[2:5]
    # what a physicist does with what it finds
    r = got[0]
    assert np.array_equal(r.T, client.result(r.id).T) and r.sweep == tour.id
    frame = r.curves()
    assert len(frame) == r.tau.size and frame["job_id"].unique().tolist() == [r.id]
    assert np.allclose(frame["T"], r.T) and np.allclose(frame["T_consistent"],
                                                        r.theory("consistent").T)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    try:
        assert r.plot().get_xscale() == "log"
    finally:
        plt.close("all")


def test_find_jobs_refuses_bad_filters(server, client, tour):
    """The client's own ValidationError (nothing sent) for an unknown filter, NaN and an
    infinity where none is allowed; the server's 422 for a value out of range or a bad sort,
    naming the filter."""
    sent: list[str] = []
    http = httpx.Client(event_hooks={"request": [lambda r: sent.append(str(r.url))]})
    with roughgas.Client(server.url, http_client=http) as counted:
        for bad, field in ((dict(epsx=0.9), "epsx"), (dict(seed=1), "seed"),
                           (dict(eps=math.nan), "eps"), (dict(eps_min=math.inf), "eps_min"),
                           (dict(mu=[0.1, math.nan]), "mu"), (dict(mu_max=-math.inf), "mu_max"),
                           (dict(state="finished"), "state"), (dict(sweep="one"), "sweep")):
            with pytest.raises(roughgas.ValidationError) as info:
                counted.find_jobs(**bad)
            assert info.value.status is None and info.value.fields == [field], bad
    http.close()
    assert sent == []
    for bad, field in ((dict(eps=2.0), "eps"), (dict(n_particles_min=1), "n_particles_min"),
                       (dict(sort="speed"), "sort")):
        found = client.find_jobs(**bad)
        with pytest.raises(roughgas.ValidationError) as info:
            next(found)
        assert info.value.status == 422 and field in info.value.fields, bad


def test_client_to_dataframe_over_the_store(server, client, tour):
    pd = pytest.importorskip("pandas")
    df = client.to_dataframe(sweep=tour.id)
    assert isinstance(df, pd.DataFrame) and df.index.name == "job_id"
    assert list(df.index) == sorted(tour.job_ids)
    assert list(df.columns[:5]) == ["sweep", "sweep_ids", "state", "seed", "kernel_version"]
    for col in ("eps", "mu", "beta0", "n_particles", "tau_max", "tau_reached", "final.T",
                "final.R_over_T", "measured", "theory.consistent.agrees"):
        assert col in df.columns, col
    health = client.health()
    assert (df["sweep"] == tour.id).all() and (df["kernel_version"] == health.kernel_version).all()
    assert (df["tau_reached"] == df["tau_max"]).all()  # every job ran to its end
    for r in tour.results():
        assert df.loc[r.id, "final.T"] == pytest.approx(r.T[-1]) and df.loc[r.id, "seed"] == r.seed
    # the rows of Sweep.to_dataframe, the same numbers
    pd.testing.assert_frame_equal(df, tour.to_dataframe())
    # the whole store: every job GET /jobs counts
    total = httpx.get(server.url + "/jobs", params={"limit": 1}).json()["total"]
    assert len(client.to_dataframe()) == total >= 8
    # filters as find_jobs has them; nothing found is an empty frame with the id columns
    assert list(client.to_dataframe(sweep=tour.id, mu_min=1e9).index) == \
        _expected(tour, lambda p: p["mu"] == math.inf)
    empty = client.to_dataframe(sweep=tour.id, eps=0.5)
    assert empty.empty and empty.index.name == "job_id" and "state" in empty.columns
    with pytest.raises(roughgas.ValidationError):
        client.to_dataframe(speed=1)


def test_client_to_dataframe_names_the_extra_without_pandas(client, tour, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match=r"Client.to_dataframe\(\).*roughgas\[pandas\]"):
        client.to_dataframe(sweep=tour.id)
