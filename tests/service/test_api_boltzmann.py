"""The Boltzmann-level reference through a real server (routes/jobs.py, boltzmann.py): a sweep
over method ["edmd", "dsmc"] runs both; the curve of the event-driven job carries the DSMC jobs'
mean (``boltzmann``: T equal to the DSMC curves', with the standard error of the replicas) and
the split of its deviation from theory, which equals boltzmann.split on the same arrays, and
none when asked without it (``boltzmann=false``); no block while the DSMC job is not done; POST /jobs/{id}/boltzmann queues one (and a repost
returns it); GET /jobs filters on the method (edmd includes the jobs stored without it)."""
from __future__ import annotations

import json
import math
import sqlite3

import numpy as np
import pytest

from roughgas_service import analysis, boltzmann, params

from support.server import wait_for
from support.sweeps import LONG, SMALL, post_sweep, wait_job, wait_sweep

POINT = dict(SMALL, eps=[0.9], mu=[0.2], beta0=[0.5])


def curve(c, job_id: int) -> dict:
    r = c.get(f"/jobs/{job_id}/curve")
    assert r.status_code == 200, r.text
    return r.json()


def floats(values) -> np.ndarray:
    return np.array([math.nan if v is None else v for v in values], dtype=float)


@pytest.fixture(scope="module")
def both(server):
    """One point run by both methods, 2 replicas each: {"edmd": [ids], "dsmc": [ids]}."""
    with server.client() as c:
        created = post_sweep(c, dict(POINT, method=["edmd", "dsmc"], replicas=2, seed=301))
        wait_sweep(c, created["sweep"]["id"], 120)
        jobs = c.get(f"/sweeps/{created['sweep']['id']}/jobs").json()["items"]
    by = {m: [j["id"] for j in jobs if j["params"]["method"] == m] for m in ("edmd", "dsmc")}
    assert [len(v) for v in by.values()] == [2, 2]
    return by


def test_the_edmd_curve_carries_the_mean_of_the_dsmc_runs_and_the_split(client, both):
    edmd = curve(client, both["edmd"][0])
    dsmc = [curve(client, j) for j in both["dsmc"]]
    block = edmd["boltzmann"]
    assert block["job_ids"] == both["dsmc"] and block["replicas"] == 2
    assert block["tau"] == edmd["tau"] == dsmc[0]["tau"]  # one grid: the values themselves
    for q in ("T", "R"):
        runs = np.array([d["simulation"][q] for d in dsmc])
        np.testing.assert_allclose(floats(block[q]), runs.mean(axis=0), rtol=1e-13)
        np.testing.assert_allclose(floats(block[f"{q}_se"]), runs.std(axis=0, ddof=1)
                                   / math.sqrt(2), rtol=1e-12, atol=1e-300)
    # the split is boltzmann.split of the same arrays, from tau = max(tau_min, 1) on
    sim = {"tau": np.array(edmd["tau"]), **{q: floats(edmd["simulation"][q]) for q in "TR"}}
    ref = {"replicas": 2, **{k: floats(block[k]) for k in ("T", "R", "T_se", "R_se")}}
    theory = {n: {q: floats(t[q]) for q in "TR"} for n, t in edmd["theory"].items()}
    expect = boltzmann.split(sim, ref, theory, analysis.LATE_TAU_MIN)
    got = block["split"]
    assert got["tau_from"] == analysis.LATE_TAU_MIN == max(SMALL.get("tau_min", 0.01), 1.0)
    assert got["spatial"] == expect["spatial"] and got["replicas"] == 2
    for name, parts in expect["theory"].items():
        assert {q: got["theory"][name][q] for q in "TR"} == parts, name
        T = parts["T"]
        assert 1 + T["total"]["final"] == pytest.approx(
            (1 + T["closure"]["final"]) * (1 + T["spatial"]["final"]))
    # the split's total is the summary's deviation at the end
    summary = client.get(f"/jobs/{both['edmd'][0]}").json()["summary"]
    assert got["theory"]["consistent"]["T"]["total"]["final"] == pytest.approx(
        summary["theory"]["consistent"]["deviation"]["T_final"])
    # a DSMC job is a reference: its own curve has none
    assert all(d["boltzmann"] is None for d in dsmc)


def test_a_curve_asked_without_the_reference_is_the_same_curve_without_it(client, both):
    """boltzmann=false leaves the block out (null) and nothing else; the replicas of a point
    carry the same reference T and R (one collision rule, one tau grid: what lets the
    dashboard ask for it once a point); a value that is no boolean is a 422 naming it."""
    first, second = (curve(client, j) for j in both["edmd"])
    r = client.get(f"/jobs/{both['edmd'][1]}/curve", params={"boltzmann": "false"})
    assert r.status_code == 200 and r.json()["boltzmann"] is None
    assert dict(r.json(), boltzmann=second["boltzmann"]) == second
    assert second["simulation"] != first["simulation"]  # two runs ...
    for k in ("tau", "T", "R", "T_se", "R_se", "replicas", "job_ids"):
        assert first["boltzmann"][k] == second["boltzmann"][k], k  # ... one reference
    r = client.get(f"/jobs/{both['edmd'][0]}/curve", params={"boltzmann": "maybe"})
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "boltzmann"


def test_the_jobs_search_filters_on_the_method(server, client, both):
    dsmc = client.get("/jobs", params={"method": "dsmc", "limit": 500}).json()["items"]
    edmd = client.get("/jobs", params={"method": "edmd", "limit": 500}).json()["items"]
    assert {j["params"]["method"] for j in dsmc} == {"dsmc"} and set(both["dsmc"]) <= \
        {j["id"] for j in dsmc}
    assert {j["params"]["method"] for j in edmd} == {"edmd"} and set(both["edmd"]) <= \
        {j["id"] for j in edmd}
    everything = client.get("/jobs", params={"limit": 500}).json()["total"]
    assert len(dsmc) + len(edmd) == everything
    # an event-driven job is stored without "method" (as every job before it existed) and
    # found by method=edmd all the same
    with sqlite3.connect(server.db) as db:
        stored = json.loads(db.execute("SELECT params FROM jobs WHERE id = ?",
                                       (both["edmd"][0],)).fetchone()[0])
    assert "method" not in stored


def test_a_reference_requested_for_a_job_is_queued_and_then_drawn(server, client):
    """POST /jobs/{id}/boltzmann while both workers run long jobs: the DSMC job waits, and the
    curve has no block; once the long jobs are cancelled it runs, and the curve has it.  The
    same request again returns the same sweep (200)."""
    alone = post_sweep(client, dict(POINT, eps=[0.85], seed=302))
    wait_sweep(client, alone["sweep"]["id"], 120)
    job_id = alone["job_ids"][0]
    assert curve(client, job_id)["boltzmann"] is None  # no DSMC job of this rule anywhere
    busy = post_sweep(client, dict(LONG, replicas=2, seed=303, priority=10))
    wait_for(lambda: client.get(f"/sweeps/{busy['sweep']['id']}").json()["counts"]["running"]
             == 2, 60, what="both workers busy")
    r = client.post(f"/jobs/{job_id}/boltzmann", json={"n_particles": 2000, "replicas": 1})
    assert r.status_code == 201, r.text
    made = r.json()
    assert made["sweep"]["label"] == f"Boltzmann (DSMC) reference of job {job_id}"
    assert made["jobs_new"] == 1 and not made["existing"]
    (dsmc_id,) = made["job_ids"]
    dsmc = client.get(f"/jobs/{dsmc_id}").json()
    assert dsmc["params"] == dict(client.get(f"/jobs/{job_id}").json()["params"],
                                  method="dsmc", n_particles=2000)
    assert curve(client, job_id)["boltzmann"] is None
    assert client.get(f"/jobs/{dsmc_id}").json()["state"] == "queued"  # after the read above
    again = client.post(f"/jobs/{job_id}/boltzmann", json={"n_particles": 2000})
    assert again.status_code == 200 and again.json()["existing"]
    assert again.json()["sweep"]["id"] == made["sweep"]["id"]
    assert again.json()["job_ids"] == [dsmc_id]
    client.post(f"/sweeps/{busy['sweep']['id']}/cancel")
    wait_job(client, dsmc_id, lambda j: j["state"] == "done", 120, "the DSMC job done")
    block = curve(client, job_id)["boltzmann"]
    assert block["job_ids"] == [dsmc_id]
    np.testing.assert_array_equal(floats(block["T"]),
                                  floats(curve(client, dsmc_id)["simulation"]["T"]))
    assert all(v is None for v in block["T_se"])  # one replica: no standard error


def test_what_cannot_have_a_reference_is_refused_clearly(server, client, both):
    r = client.post("/jobs/999999/boltzmann")
    assert r.status_code == 404 and r.json()["detail"][0]["field"] == "job_id"
    r = client.post(f"/jobs/{both['dsmc'][0]}/boltzmann")
    assert r.status_code == 409 and "itself a DSMC job" in r.json()["detail"]
    edmd = both["edmd"][0]
    # out of the bounds the sweep's fields declare (params.py): their range; over the DSMC cap
    # (ROUGHGAS_MAX_N_PARTICLES_DSMC, 10^7 here): the cap's number
    n_range = f"integer in [2, {params.KERNEL_MAX_PARTICLES}] and <= "
    for body, field, allowed in (
            ({"n_particles": 2 * 10**7}, "n_particles", "integer in [2, 10000000] for method "
             "dsmc"),
            ({"n_particles": 1}, "n_particles", n_range),
            ({"n_particles": params.KERNEL_MAX_PARTICLES + 1}, "n_particles", n_range),
            ({"n_particles": 2.5}, "n_particles", n_range),
            ({"replicas": 0}, "replicas", f"integer in [1, {params.MAX_GRID}]"),
            ({"replicas": params.MAX_GRID + 1}, "replicas", f"integer in [1, {params.MAX_GRID}]"),
            ({"colour": "red"}, "colour", "no such field")):
        r = client.post(f"/jobs/{edmd}/boltzmann", json=body)
        assert r.status_code == 422, (body, r.text)
        detail = r.json()["detail"]
        assert [d["field"] for d in detail] == [field], detail
        assert detail[0]["allowed"].startswith(allowed) and field in detail[0]["msg"], detail
        if field == "n_particles" and allowed == n_range:
            assert "ROUGHGAS_MAX_N_PARTICLES_DSMC (dsmc)" in detail[0]["allowed"]
    assert "ROUGHGAS_MAX_N_PARTICLES_DSMC" in client.post(
        f"/jobs/{edmd}/boltzmann", json={"n_particles": 2 * 10**7}).json()["detail"][0]["msg"]
    with server.client(token=False) as anonymous:
        r = anonymous.post(f"/jobs/{edmd}/boltzmann")
        assert r.status_code == 401


def test_the_reference_is_documented_in_the_schema(client):
    doc = client.get("/openapi.json").json()
    schemas = doc["components"]["schemas"]
    block = schemas["BoltzmannOut"]["properties"]
    assert {"tau", "T", "R", "T_se", "R_se", "replicas", "job_ids", "split"} <= set(block)
    assert block["replicas"]["minimum"] == 1 and all(block[k].get("description")
                                                      for k in block if k != "split")
    assert "boltzmann" in schemas["CurveOut"]["properties"]
    op = doc["paths"]["/jobs/{job_id}/boltzmann"]["post"]
    assert {"200", "201", "401", "404", "409", "422"} <= set(op["responses"])
    body = schemas["BoltzmannRequest"]["properties"]
    assert body["replicas"]["minimum"] == 1 and body["replicas"]["default"] == 1
