"""The HTTP API against a real server (uvicorn + 2 worker processes, a temporary database):
round trip, theory endpoints, pagination, CSV, dedup, cancellation, bad input, auth, and 20
concurrent clients."""
from __future__ import annotations

import csv
import io
import json
import math
import os
import sqlite3
import threading
import time

import httpx
import pytest

from roughgas_service.binding import kernel_version

from support.server import wait_for
from support.sweeps import LONG, SMALL, TOKEN, post_sweep, wait_job, wait_sweep

#: duration of the concurrent-clients test (the issue's 30 s by default)
CONCURRENCY_S = float(os.environ.get("ROUGHGAS_TEST_CONCURRENCY_S", "30"))


def db_counts(server) -> dict[str, int]:
    conn = sqlite3.connect(f"file:{server.db}?mode=ro", uri=True)
    try:
        return {t: conn.execute(f"SELECT COUNT(*) FROM {t}").fetchone()[0]
                for t in ("sweeps", "jobs", "sweep_jobs")}
    finally:
        conn.close()


def test_health(server, client):
    h = client.get("/health").json()
    assert h["status"] == "ok" and h["kernel_version"] == kernel_version() and h["schema_version"] == 3
    assert h["workers_alive"] == 2 and len(h["workers"]) == 2
    assert set(h["jobs"]) == {"queued", "running", "done", "failed", "cancelled"}
    assert client.get("/openapi.json").status_code == 200
    assert client.get("/docs").status_code == 200


def test_round_trip_curves_histograms_theory_csv(client):
    body = dict(SMALL, eps=[0.9, 0.7], mu=[0.2, "inf"], beta0=[0.5], histogram_taus=[1.0, 50.0],
                snapshot_taus=[10.0], seed=101, label="round trip")
    out = post_sweep(client, body)
    assert out["jobs_new"] == 4 and out["jobs_reused"] == 0 and len(out["job_ids"]) == 4
    sweep = out["sweep"]
    assert sweep["n_jobs"] == 4 and sweep["label"] == "round trip"
    assert sweep["spec"]["mu"] == [0.2, "inf"]
    done = wait_sweep(client, sweep["id"], 90)
    assert done["counts"]["done"] == 4 and done["progress"] == 1.0

    page = client.get(f"/sweeps/{sweep['id']}/jobs", params={"limit": 3}).json()
    assert page["total"] == 4 and len(page["items"]) == 3
    rest = client.get(f"/sweeps/{sweep['id']}/jobs", params={"limit": 3, "offset": 3}).json()
    assert len(rest["items"]) == 1
    jobs = page["items"] + rest["items"]
    assert {j["id"] for j in jobs} == set(out["job_ids"])
    inf_job = next(j for j in jobs if j["params"]["mu"] == "inf" and j["params"]["eps"] == 0.7)
    assert inf_job["summary"]["counts"]["sliding"] == 0
    for j in jobs:
        assert j["state"] == "done" and j["sweep_ids"] == [sweep["id"]]
        assert "tau" not in j["summary"]  # summaries, no arrays
        assert j["summary"]["measured"] in ("constant_ratio", "surviving_rotation",
                                            "undetermined")

    jid = inf_job["id"]
    job = client.get(f"/jobs/{jid}").json()
    assert job["params"]["mu"] == "inf" and job["progress"]["fraction"] == 1.0
    curve = client.get(f"/jobs/{jid}/curve").json()
    n = SMALL["samples"] + 1
    assert len(curve["tau"]) == n and curve["tau"][0] == 0.0
    assert len(curve["simulation"]["T"]) == n and curve["simulation"]["T"][0] == pytest.approx(1)
    for th in ("paper", "consistent"):
        assert len(curve["theory"][th]["T"]) == n and len(curve["theory"][th]["R"]) == n
    # the theory beside the job is the theory endpoint's on the same grid
    tc = client.get("/theory/curve", params={"eps": 0.7, "mu": "inf", "beta0": 0.5,
                                             "tau_min": 0.01, "tau_max": 50, "n": 24,
                                             "theory": "consistent"}).json()
    assert tc["T"][-1] == pytest.approx(curve["theory"]["consistent"]["T"][-1], rel=1e-6)

    text = client.get(f"/jobs/{jid}/curve", params={"format": "csv"})
    assert text.headers["content-type"].startswith("text/csv")
    rows = list(csv.reader(io.StringIO(text.text)))
    assert rows[0][:3] == ["tau", "T", "R"] and "T_paper" in rows[0] and "R_consistent" in rows[0]
    assert len(rows) == n + 1
    assert float(rows[-1][1]) == curve["simulation"]["T"][-1]

    hist = client.get(f"/jobs/{jid}/histograms").json()["histograms"]
    assert [(h["tau"], h["quantity"]) for h in hist] == [(1.0, "ln_w"), (1.0, "v"),
                                                         (50.0, "ln_w"), (50.0, "v")]
    assert all(sum(h["counts"]) + h["excluded"] == SMALL["n_particles"] for h in hist)
    snaps = client.get(f"/jobs/{jid}/snapshots").json()["snapshots"]
    assert len(snaps) == 1 and len(snaps[0]["v"]) == SMALL["n_particles"]


def test_list_sweeps_paginated_and_filtered(client):
    for i in range(3):
        post_sweep(client, dict(SMALL, seed=200 + i, eps=[0.8]))
    page = client.get("/sweeps", params={"limit": 2}).json()
    assert page["limit"] == 2 and len(page["items"]) == 2 and page["total"] >= 3
    ids = [s["id"] for s in page["items"]]
    nxt = client.get("/sweeps", params={"limit": 2, "offset": 2}).json()
    assert not set(ids) & {s["id"] for s in nxt["items"]}
    wait_for(lambda: client.get("/health").json()["jobs"]["queued"] == 0 and
             client.get("/health").json()["jobs"]["running"] == 0, 60, what="idle")
    done = client.get("/sweeps", params={"state": "done", "limit": 500}).json()
    assert done["total"] >= 3 and all(s["state"] == "done" for s in done["items"])
    assert client.get("/sweeps", params={"state": "queued"}).json()["total"] == 0


def test_dedup_same_sweep_twice_runs_each_job_once(client):
    body = dict(SMALL, eps=[0.85, 0.75], mu=[0.15], seed=303, replicas=2)
    a = post_sweep(client, body)
    b = post_sweep(client, body)
    assert a["jobs_new"] == 4 and b["jobs_new"] == 0 and b["jobs_reused"] == 4
    assert a["job_ids"] == b["job_ids"]
    assert b["sweep"]["id"] == a["sweep"]["id"]  # the same sweep (issue 14)
    wait_sweep(client, a["sweep"]["id"])
    assert wait_sweep(client, b["sweep"]["id"])["counts"]["done"] == 4
    for jid in a["job_ids"]:
        j = client.get(f"/jobs/{jid}").json()
        assert j["attempts"] == 0 and j["sweep_ids"] == [a["sweep"]["id"]]
    seeds = {client.get(f"/jobs/{jid}").json()["seed"] for jid in a["job_ids"]}
    assert len(seeds) == 2  # two replicas, the same two seeds at both grid points
    c = post_sweep(client, dict(body, force=True))
    assert c["jobs_new"] == 4 and not set(c["job_ids"]) & set(a["job_ids"])
    wait_sweep(client, c["sweep"]["id"])
    for old, new in zip(a["job_ids"], c["job_ids"]):  # a rerun gives the identical curve
        assert client.get(f"/jobs/{old}/curve").json()["simulation"] == \
            client.get(f"/jobs/{new}/curve").json()["simulation"]


def _worker_of(server, jid):
    return [w["id"] for w in server.health()["workers"] if w["job_id"] == jid]


def test_cancel_running_job_and_sweep_stop_within_one_chunk(server, client):
    a = post_sweep(client, dict(LONG, seed=404))
    jid = a["job_ids"][0]
    wait_job(client, jid, lambda j: j["state"] == "running" and j["progress"]["tau"] > 1.0, 60)
    assert _worker_of(server, jid)
    t0 = time.monotonic()
    r = client.post(f"/jobs/{jid}/cancel")
    assert r.status_code == 200 and r.json()["state"] == "cancelled"
    wait_for(lambda: not _worker_of(server, jid), 5, what="the worker to drop the job")
    assert time.monotonic() - t0 < 2.0  # one chunk (<= 0.5 s) plus a heartbeat
    assert client.get(f"/jobs/{jid}/curve").status_code == 409

    b = post_sweep(client, dict(LONG, eps=[0.999, 0.9985], seed=405))
    sid = b["sweep"]["id"]
    wait_for(lambda: client.get(f"/sweeps/{sid}").json()["counts"]["running"] == 2, 60,
             what="both jobs running")
    t0 = time.monotonic()
    s = client.post(f"/sweeps/{sid}/cancel").json()
    assert s["state"] == "cancelled" and s["counts"]["cancelled"] == 2
    wait_for(lambda: not any(_worker_of(server, j) for j in b["job_ids"]), 5,
             what="the workers to drop the jobs")
    assert time.monotonic() - t0 < 2.0
    assert all(client.get(f"/jobs/{j}").json()["state"] == "cancelled" for j in b["job_ids"])


def test_unknown_ids_are_404(client):
    for path in ("/jobs/999999", "/jobs/999999/curve", "/jobs/999999/histograms",
                 "/sweeps/999999", "/sweeps/999999/jobs"):
        assert client.get(path).status_code == 404, path
    assert client.post("/jobs/999999/cancel").status_code == 404
    assert client.post("/sweeps/999999/cancel").status_code == 404
    assert client.get("/jobs/abc").status_code == 422


PROBLEM_KEYS = {"field", "loc", "msg", "type", "allowed"}


def test_404_bodies_have_the_shape_of_422_bodies(client):
    """One error shape: an unknown id (or a path no route serves) answers a list of problems
    naming the field, as bad input does."""
    for path, field in (("/jobs/999999", "job_id"), ("/sweeps/999999/jobs", "sweep_id"),
                        ("/jobs/999999/curve", "job_id"), ("/no/such/route", "path")):
        r = client.get(path)
        assert r.status_code == 404, path
        (problem,) = r.json()["detail"]
        assert set(problem) == PROBLEM_KEYS and problem["field"] == field, (path, problem)
        assert "999999 not found" in problem["msg"] or field == "path"
    r = client.post("/sweeps/999999/cancel")
    assert r.status_code == 404 and r.json()["detail"][0]["field"] == "sweep_id"
    bad = client.get("/jobs/abc").json()["detail"]
    assert set(bad[0]) == PROBLEM_KEYS and bad[0]["field"] == "job_id" and bad[0]["allowed"]


def test_the_schema_documents_every_sweep_field(client):
    props = client.get("/openapi.json").json()["components"]["schemas"]["SweepRequest"][
        "properties"]
    assert props and all(p.get("description") for p in props.values())


BAD = [  # (body, field named in the answer, status)
    ({"eps": [1.5]}, "eps", 422), ({"eps": [-0.1]}, "eps", 422), ({"eps": ["x"]}, "eps", 422),
    ({"mu": [-1]}, "mu", 422), ({"mu": ["infinite"]}, "mu", 422),
    ({"beta0": [-1]}, "beta0", 422), ({"beta0": [1.01]}, "beta0", 422),
    ({"beta_min": [-2]}, "beta_min", 422), ({"beta_min": [0.9]}, "beta_min", 422),
    ({"cohesion": [-1]}, "cohesion", 422), ({"n_particles": 1}, "n_particles", 422),
    ({"n_particles": 3000000}, "n_particles", 422), ({"n_particles": 3.5}, "n_particles", 422),
    ({"n_particles": "many"}, "n_particles", 422), ({"volume_fraction": 0.9}, "volume_fraction", 422),
    ({"n_particles": 8, "volume_fraction": 0.3}, "volume_fraction", 422), ({"q": 0}, "q", 422),
    ({"tau_min": 0}, "tau_min", 422), ({"tau_max": 0}, "tau_max", 422),
    ({"tau_max": 1e13}, "tau_max", 422), ({"tau_min": 5, "tau_max": 1}, "tau_min", 422),
    ({"samples": 1}, "samples", 422), ({"samples": 10 ** 6}, "samples", 422),
    ({"histogram_taus": [1e9]}, "histogram_taus", 422), ({"snapshot_taus": [-1]}, "snapshot_taus", 422),
    ({"t_c": -1}, "t_c", 422), ({"tc_mode": "x"}, "tc_mode", 422),
    ({"equilibration": -1}, "equilibration", 422), ({"replicas": 0}, "replicas", 422),
    ({"seed": -5}, "seed", 422), ({"seed": 2 ** 64}, "seed", 422), ({"priority": 10 ** 6}, "priority", 422),
    ({"force": "maybe"}, "force", 422), ({"bogus": 1}, "bogus", 422),
    ({"eps": [0.1 * i for i in range(10)], "mu": [0.01 * i for i in range(1, 11)],
      "beta0": [0.5], "replicas": 101}, "replicas", 422),  # 10 x 10 x 101 > 10 000 jobs
    ({"snapshot_taus": [1, 2, 3]}, "snapshot_taus", 422),  # 2e6 x 3 values > the cap
]
RAW_BAD = [  # raw bodies: NaN/Infinity literals, wrong JSON types, broken JSON
    ('{"eps": [NaN]}', "eps"), ('{"tau_max": NaN}', "tau_max"), ('{"eps": 0.5, "q": Infinity}', "q"),
    ('{"mu": [NaN]}', "mu"), ('{"eps": {"a": 1}}', "eps"), ('[1, 2]', "body"), ('{"eps": [0.5', "body"),
]


def test_bad_input_table_names_the_field_and_changes_nothing(server, client):
    before = db_counts(server)
    for body, field, status in BAD:
        body = dict(body)
        if body.get("snapshot_taus") == [1, 2, 3]:
            body["n_particles"] = 2_000_000
        r = client.post("/sweeps", json=body)
        assert r.status_code == status, (body, r.text)
        detail = r.json()["detail"]
        assert any(d["field"] == field and field in d["msg"] for d in detail), (body, detail)
        assert any(d.get("allowed") for d in detail if d["field"] == field), (body, detail)
    for raw, field in RAW_BAD:
        r = client.post("/sweeps", content=raw, headers={"content-type": "application/json"})
        assert r.status_code == 422, (raw, r.text)
        assert any(d["field"] == field for d in r.json()["detail"]), (raw, r.text)
    big = json.dumps({"eps": [0.5] * 300_000})  # > 1 MiB
    r = client.post("/sweeps", content=big, headers={"content-type": "application/json"})
    assert r.status_code == 413 and "bytes" in r.json()["detail"][0]["msg"]
    for path, params, field in [
            ("/theory/curve", {"eps": 2}, "eps"), ("/theory/curve", {"mu": "nan"}, "mu"),
            ("/theory/curve", {"theory": "other"}, "theory"), ("/theory/critical", {"q": 0}, "q"),
            ("/theory/asymptote", {"R0": -1}, "R0"), ("/theory/curve", {"n": 1}, "n"),
            ("/theory/phase-diagram", {"eps_points": 1}, "eps_points"),
            ("/theory/curve", {"beta_min": 0.1}, "beta_min"), ("/theory/curve", {"zzz": 1}, "zzz"),
            ("/sweeps", {"limit": 0}, "limit"), ("/sweeps", {"state": "bad"}, "state")]:
        r = client.get(path, params=params)
        assert r.status_code == 422, (path, params, r.text)
        assert any(d["field"] == field for d in r.json()["detail"]), (path, params, r.text)
    assert db_counts(server) == before


def test_token_required_for_mutations(server):
    with server.client(token=False) as anon:
        assert anon.get("/health").status_code == 200  # reads stay open
        assert anon.get("/sweeps").status_code == 200
        before = db_counts(server)
        for path in ("/sweeps", "/sweeps/1/cancel", "/jobs/1/cancel"):
            r = anon.post(path, json=SMALL)
            assert r.status_code == 401 and r.json()["detail"][0]["field"] == "authorization"
            assert r.headers["www-authenticate"] == "Bearer"
        r = anon.post("/sweeps", json=SMALL, headers={"Authorization": "Bearer wrong"})
        assert r.status_code == 401
        r = anon.post("/sweeps", json=SMALL, headers={"Authorization": TOKEN})
        assert r.status_code == 401
        assert db_counts(server) == before


def test_theory_endpoints(client):
    c = client.get("/theory/critical", params={"eps": 0.9, "beta0": 0.5}).json()
    assert c["mu1"] == pytest.approx(0.08507, abs=2e-5) and c["mu2"] == pytest.approx(0.16222,
                                                                                      abs=2e-5)
    c2 = client.get("/theory/critical", params={"eps": 0.9, "beta0": 0.5,
                                                "theory": "consistent"}).json()
    assert c2["mu2"] == pytest.approx(math.sqrt(0.1 / 1.9), rel=1e-6)
    a = client.get("/theory/asymptote", params={"eps": 0.97, "mu": "inf", "beta0": 0.44}).json()
    assert a["phase"] == "rough" and a["reached"] == "constant_ratio" and a["ratio"] > 0
    s = client.get("/theory/asymptote", params={"eps": 0.3, "mu": 0.01, "beta0": 0.5}).json()
    assert s["phase"] == "smooth" and s["ratio"] is None and s["zeros"] == []
    curve = client.get("/theory/curve", params={"eps": 0.9, "mu": 0.1, "beta0": 0.5, "n": 50,
                                                "beta_min": -0.5, "theory": "consistent"}).json()
    assert len(curve["tau"]) == 50 and curve["T"][0] < 1.0
    pd = client.get("/theory/phase-diagram", params={"beta0": 0.5, "eps_points": 5}).json()
    assert len(pd["eps"]) == 5 and len(pd["mu1"]) == 5 and all(
        m1 <= m2 + 1e-12 for m1, m2 in zip(pd["mu1"], pd["mu2"]))


def test_twenty_concurrent_clients(server):
    errors: list[str] = []
    stats = {"requests": 0, "sweeps": 0}
    lock = threading.Lock()
    end = time.monotonic() + CONCURRENCY_S

    def client_loop(k: int):
        with server.client() as c:
            i = 0
            while time.monotonic() < end:
                i += 1
                try:
                    body = dict(SMALL, n_particles=100, tau_max=2.0, samples=5,
                                equilibration=5.0, seed=10_000 + 1000 * k + i, eps=[0.8])
                    r = c.post("/sweeps", json=body)
                    calls = [r]
                    if r.status_code == 201:
                        sid = r.json()["sweep"]["id"]
                        jid = r.json()["job_ids"][0]
                        calls += [c.get(f"/sweeps/{sid}"), c.get(f"/jobs/{jid}"),
                                  c.get("/sweeps", params={"limit": 5, "state": "done"}),
                                  c.get(f"/sweeps/{sid}/jobs"), c.get("/health")]
                    for resp in calls:
                        if resp.status_code >= 400:
                            with lock:
                                errors.append(f"{resp.request.url}: {resp.status_code} "
                                              f"{resp.text[:200]}")
                    with lock:
                        stats["requests"] += len(calls)
                        stats["sweeps"] += 1
                except httpx.HTTPError as exc:
                    with lock:
                        errors.append(f"client {k}: {type(exc).__name__}: {exc}")

    threads = [threading.Thread(target=client_loop, args=(k,)) for k in range(20)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors[:5]
    assert stats["sweeps"] >= 20
    log = server.log()
    assert "database is locked" not in log and "Traceback" not in log
    with server.client() as c:  # the queue drains: every submitted job runs
        wait_for(lambda: (lambda h: h["jobs"]["queued"] == 0 and h["jobs"]["running"] == 0)(
            c.get("/health").json()), 120, 0.2, "the queue to drain")
        assert c.get("/health").json()["jobs"]["failed"] == 0
