"""GET /jobs against a real server: filters on every job parameter (exact values, _min/_max
ranges, mu = inf), state, sweep and kernel version; sorting; pages; unknown query parameters
refused with 422 naming them on every listing; each value validated by its field's type; the
filters listed in the OpenAPI document from params.py's fields.  Each answer is checked against
the jobs filtered here in Python from the sweeps' own listings."""
from __future__ import annotations

import math

import pytest

from roughgas_service.binding import kernel_version
from roughgas_service.params import GRID_AXES, JOB_PARAMS, SweepParameters, scalar_type

from support.sweeps import SMALL, post_sweep, wait_sweep


def mu_of(job) -> float:
    mu = job["params"]["mu"]
    return math.inf if mu == "inf" else mu


@pytest.fixture(scope="module")
def jobs(server):
    """Two sweeps, done: A (eps 0.9 and 0.8 x mu 0.1 and inf, 2 replicas: 8 jobs) and B (eps
    0.7, mu 0.3, 200 particles: 1 job); every job of the store, from the sweeps' listings."""
    with server.client() as c:
        a = post_sweep(c, dict(SMALL, eps=[0.9, 0.8], mu=[0.1, "inf"], replicas=2, seed=7001))
        b = post_sweep(c, dict(SMALL, eps=[0.7], mu=[0.3], n_particles=200, seed=7002))
        found = {}
        for created in (a, b):
            sid = created["sweep"]["id"]
            wait_sweep(c, sid, 120)
            for j in c.get(f"/sweeps/{sid}/jobs", params={"limit": 500}).json()["items"]:
                found[j["id"]] = j
        return {"a": a["sweep"]["id"], "b": b["sweep"]["id"], "all": found}


def search(c, **params) -> list[dict]:
    r = c.get("/jobs", params={"limit": 500, **params})
    assert r.status_code == 200, (params, r.text)
    page = r.json()
    assert page["total"] == len(page["items"]) and page["limit"] == 500
    return page["items"]


def ids(items) -> list[int]:
    return [j["id"] for j in items]


def where(jobs, keep) -> list[int]:
    return sorted(i for i, j in jobs["all"].items() if keep(j))


def test_filters_on_parameters_state_sweep_and_kernel(client, jobs):
    p = lambda name: (lambda j: j["params"][name])  # noqa: E731
    assert ids(search(client, eps=0.9)) == where(jobs, lambda j: p("eps")(j) == 0.9)
    assert len(ids(search(client, eps=0.9))) == 4
    assert ids(search(client, eps=[0.9, 0.7])) == where(jobs, lambda j: p("eps")(j) in (0.9, 0.7))
    assert ids(search(client, eps=1)) == []  # 1 is 1.0: no job has it
    assert ids(search(client, mu="inf")) == where(jobs, lambda j: mu_of(j) == math.inf)
    assert ids(search(client, mu_min=0.2)) == where(jobs, lambda j: mu_of(j) >= 0.2)  # inf too
    assert ids(search(client, mu_max=0.2)) == where(jobs, lambda j: mu_of(j) <= 0.2)
    assert ids(search(client, eps_min=0.75, eps_max=0.85)) == \
        where(jobs, lambda j: 0.75 <= p("eps")(j) <= 0.85)
    assert ids(search(client, n_particles=200)) == [next(iter(
        where(jobs, lambda j: p("n_particles")(j) == 200)))]
    assert ids(search(client, n_particles_max=250, tc_mode="smooth")) == \
        where(jobs, lambda j: p("n_particles")(j) <= 250)
    assert ids(search(client, sweep=jobs["a"])) == \
        where(jobs, lambda j: jobs["a"] in j["sweep_ids"])
    assert ids(search(client, sweep=jobs["a"], mu="inf", eps=0.8)) == \
        where(jobs, lambda j: mu_of(j) == math.inf and p("eps")(j) == 0.8)
    mine = search(client, sweep=jobs["b"], state="done", kernel_version=kernel_version())
    assert ids(mine) == where(jobs, lambda j: jobs["b"] in j["sweep_ids"])
    assert search(client, sweep=jobs["a"], state=["queued", "failed"]) == []
    assert search(client, sweep=jobs["a"], kernel_version="0.0.0-none") == []
    assert search(client, histogram_taus="[]", sweep=jobs["b"])[0]["id"] in jobs["all"]
    assert search(client, tau_max=SMALL["tau_max"], tau_max_max=1e3, sweep=jobs["b"])


def test_sorting_and_pages(client, jobs):
    a = jobs["a"]
    by_eps = search(client, sweep=a, sort="-eps")
    assert [j["params"]["eps"] for j in by_eps] == sorted(
        (j["params"]["eps"] for j in by_eps), reverse=True)
    assert ids(by_eps[:4]) == sorted(ids(by_eps[:4]), reverse=True)  # then by id, descending
    by_mu = search(client, sweep=a, sort="mu")
    assert [mu_of(j) for j in by_mu] == sorted(mu_of(j) for j in by_mu)  # inf last
    finished = search(client, sort="-finished_at")
    assert [j["finished_at"] for j in finished] == sorted(
        (j["finished_at"] for j in finished), reverse=True)
    pages, offset = [], 0
    while True:
        r = client.get("/jobs", params={"sweep": a, "limit": 3, "offset": offset}).json()
        assert r["total"] == 8 and r["limit"] == 3 and r["offset"] == offset
        if not r["items"]:
            break
        pages.append(ids(r["items"]))
        offset += 3
    assert [len(p) for p in pages] == [3, 3, 2]
    assert sum(pages, []) == sorted(where(jobs, lambda j: a in j["sweep_ids"]))
    item = client.get("/jobs", params={"sweep": a, "limit": 1}).json()["items"][0]
    assert item == client.get(f"/jobs/{item['id']}").json()  # the shape of GET /jobs/{id}


@pytest.mark.parametrize("params, field", [
    ({"eps": 2}, "eps"), ({"eps": "x"}, "eps"), ({"eps_min": -0.1}, "eps_min"),
    ({"mu": "nan"}, "mu"), ({"mu_min": -1}, "mu_min"), ({"mu_max": "lots"}, "mu_max"),
    ({"n_particles": 3.5}, "n_particles"), ({"n_particles_min": 1}, "n_particles_min"),
    ({"tc_mode": "sticky"}, "tc_mode"), ({"state": "finished"}, "state"), ({"sweep": 0}, "sweep"),
    ({"sort": "-colour"}, "sort"), ({"limit": 501}, "limit"), ({"histogram_taus": "[-1]"},
                                                                "histogram_taus"),
    ({"colour": "red"}, "colour"), ({"eps_minimum": 0.1}, "eps_minimum"),
    ({"method": "md"}, "method"),
])
def test_bad_filters_name_the_parameter_and_what_is_allowed(client, params, field):
    r = client.get("/jobs", params=params)
    assert r.status_code == 422, (params, r.text)
    detail = r.json()["detail"]
    assert [d["field"] for d in detail] == [field], detail
    assert field in detail[0]["msg"] and detail[0]["allowed"], detail


def test_every_listing_refuses_unknown_query_parameters(client, jobs):
    """One mechanism (models.QueryModel): each route's query string is a model that forbids
    what it does not declare."""
    job = next(iter(jobs["all"]))
    for path in ("/jobs", "/sweeps", f"/sweeps/{jobs['a']}/jobs", f"/jobs/{job}/curve",
                 f"/sweeps/{jobs['a']}/curves", "/theory/curve"):
        r = client.get(path, params={"colour": "red", "size": 3})
        assert r.status_code == 422, (path, r.text)
        assert sorted(d["field"] for d in r.json()["detail"]) == ["colour", "size"], path


def test_the_filters_derive_from_the_parameters_and_are_documented(client):
    """/openapi.json lists, for GET /jobs, every job parameter of params.py with its
    description, and a _min/_max range for each number, with the field's own bounds."""
    op = client.get("/openapi.json").json()["paths"]["/jobs"]["get"]
    params = {p["name"]: p for p in op["parameters"]}
    numbers = [n for n in JOB_PARAMS if scalar_type(SweepParameters.model_fields[n]) in
               (int, float)]
    assert {"n_particles", "eps", "mu", "samples"} <= set(numbers)
    expected = {*JOB_PARAMS, *(f"{n}_{e}" for n in numbers for e in ("min", "max")),
                "state", "sweep", "kernel_version", "sort", "limit", "offset"}
    assert set(params) == expected
    for name in JOB_PARAMS:
        info = SweepParameters.model_fields[name]
        assert params[name]["in"] == "query" and not params[name].get("required")
        assert params[name]["description"].startswith(info.description), name
    eps = params["eps"]["schema"]
    assert eps["type"] == "array" and (eps["items"]["minimum"], eps["items"]["maximum"]) == (0, 1)
    assert params["eps_min"]["schema"]["maximum"] == 1
    assert params["n_particles_min"]["schema"]["type"] == "integer"
    assert {"const": "inf"} in params["mu_max"]["schema"]["anyOf"]
    assert set(GRID_AXES) <= set(params)
