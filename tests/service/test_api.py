"""The HTTP API against a real server (uvicorn + 2 worker processes, a temporary database):
round trip, theory endpoints, pagination, CSV, dedup, cancellation, bad input, auth, 20
concurrent clients; the same sweep posted twice, cancelling a finished sweep, the grid cap's
message, /health degraded, the consistent theory by default, /docs and /redoc offline; then the
hardening of issue 11: numbers beyond the float range, chunked bodies, the token before the
body, an unusable storage (503), lists and integers as the schema says them, the expensive
phase diagram, and every operation's documented errors."""
from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import sqlite3
import threading
import time

import httpx
import pytest

from fastapi.testclient import TestClient

from roughgas_service.api import create_app
from roughgas_service.binding import kernel_version
from roughgas_service.settings import Settings
from roughgas_service.storage import SQLiteStorage

from support.server import wait_for
from support.sweeps import LONG, SMALL, TOKEN, post_sweep, wait_job, wait_sweep
from test_storage import fill, small_disk  # noqa: F401 (small_disk: a fixture, a real tmpfs)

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
    assert h["status"] == "ok" and h["kernel_version"] == kernel_version() and h["schema_version"] == 4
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
    b = post_sweep(client, body, status=200)  # the same sweep again: 200, not 201 (issue 14)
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
            ("/theory/curve", {"beta_min": 0.1, "theory": "paper"}, "beta_min"),
            ("/theory/curve", {"zzz": 1}, "zzz"),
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
    c = client.get("/theory/critical", params={"eps": 0.9, "beta0": 0.5,
                                               "theory": "paper"}).json()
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


# ------------------------------------------------------------------------- issue 14
def test_the_same_sweep_posted_twice_is_one_sweep_answered_200(client):
    body = dict(SMALL, eps=[0.65], seed=1401, label="twice")
    r1, r2 = (client.post("/sweeps", json=body) for _ in range(2))
    assert (r1.status_code, r2.status_code) == (201, 200)
    a, b = r1.json(), r2.json()
    assert (a["existing"], b["existing"]) == (False, True)
    assert b["sweep"]["id"] == a["sweep"]["id"] and b["job_ids"] == a["job_ids"]
    assert (b["jobs_new"], b["jobs_reused"]) == (0, 1)
    other = client.post("/sweeps", json=dict(body, seed=1402))  # another seed: another sweep
    assert other.status_code == 201 and other.json()["sweep"]["id"] != a["sweep"]["id"]
    assert other.json()["existing"] is False


def test_cancelling_a_finished_sweep_changes_nothing_and_says_so(client):
    out = post_sweep(client, dict(SMALL, eps=[0.6], seed=1403))
    done = wait_sweep(client, out["sweep"]["id"])
    r = client.post(f"/sweeps/{done['id']}/cancel")
    assert r.status_code == 200
    c = r.json()
    assert c["changed"] is False and c["jobs_cancelled"] == 0 and "nothing changed" in c["message"]
    assert {k: c[k] for k in done} == done  # the sweep as it was, in the shape of GET
    assert client.get(f"/jobs/{out['job_ids'][0]}").json()["state"] == "done"
    live = post_sweep(client, dict(LONG, seed=1404))
    c = client.post(f"/sweeps/{live['sweep']['id']}/cancel").json()
    assert c["changed"] is True and c["jobs_cancelled"] == 1 and c["state"] == "cancelled"
    again = client.post(f"/sweeps/{live['sweep']['id']}/cancel").json()
    assert again["changed"] is False and again["jobs_cancelled"] == 0


def test_a_grid_over_the_cap_names_its_axes_and_their_product(client):
    r = client.post("/sweeps", json={"eps": [0.5 + 0.001 * i for i in range(200)],
                                     "mu": [0.01 * i for i in range(60)]})
    assert r.status_code == 422
    (problem,) = r.json()["detail"]
    assert problem["field"] == "eps" and "grid eps x mu x beta0 x beta_min x cohesion x method " \
        "= 200 x 60 x 1 x 1 x 1 x 1 = 12000 points x replicas 1 = 12000 jobs > 10000" in problem["msg"]
    r = client.post("/sweeps", json={"eps": [0.5, 0.6], "replicas": 5001})
    (problem,) = r.json()["detail"]
    assert problem["field"] == "replicas" and "= 2 points x replicas 5001 = 10002 jobs" in \
        problem["msg"] and "[1, 5000]" in problem["allowed"]


def test_health_is_degraded_while_jobs_wait_without_a_worker(make_server):
    s = make_server(workers=0, token=TOKEN).start()
    with s.client() as c:
        h = c.get("/health").json()
        assert h["status"] == "ok" and h["workers_alive"] == 0  # nothing waits
        post_sweep(c, dict(SMALL, seed=1405))
        h = c.get("/health").json()
        assert h["status"] == "degraded" and h["jobs"]["queued"] == 1 and h["queue_depth"] == 1
        schema = c.get("/openapi.json").json()["components"]["schemas"]["HealthOut"]
        assert schema["properties"]["status"]["enum"] == ["ok", "degraded"]


def test_the_consistent_theory_is_the_default_and_paper_one_argument_away(client):
    params = {"eps": 0.9, "beta0": 0.5}
    default = client.get("/theory/critical", params=params).json()
    assert default["theory"] == "consistent"
    assert default["mu2"] == pytest.approx(math.sqrt(0.1 / 1.9), rel=1e-6)
    paper = client.get("/theory/critical", params=dict(params, theory="paper")).json()
    assert paper["theory"] == "paper" and paper["mu2"] == pytest.approx(0.16222, abs=2e-5)
    out = post_sweep(client, dict(SMALL, eps=[0.9], mu=[0.1], beta0=[0.5], seed=1406))
    wait_sweep(client, out["sweep"]["id"])
    summary = client.get(f"/jobs/{out['job_ids'][0]}").json()["summary"]
    verdict = summary["verdict"]
    assert verdict["theory"] == "consistent" and verdict["measured"] == summary["measured"]
    assert verdict["reached"] == summary["theory"]["consistent"]["reached"]
    assert verdict["agrees"] == summary["theory"]["consistent"]["agrees"]
    assert summary["exponents"]["window"][0] >= 1.0  # the first collisions are ignored
    assert set(summary["theory"]) == {"paper", "consistent"}  # both, always
    props = client.get("/openapi.json").json()["components"]["schemas"]["JobOut"]["properties"]
    text = props["summary"]["description"]
    assert "agrees" in text and "tau < 1" in text and "verdict" in text


def _local_urls(html: str) -> list[str]:
    """Every URL the page loads (src, href, the OpenAPI url), asserting none is off-site."""
    urls = re.findall(r'(?:src|href)="([^"]+)"', html) + re.findall(r"url: '([^']+)'", html) \
        + re.findall(r'spec-url="([^"]+)"', html)
    assert urls and not [u for u in urls if re.match(r"^(https?:)?//", u)], urls
    assert "cdn" not in html.lower() and "googleapis" not in html
    return urls


def test_docs_and_redoc_are_served_without_a_cdn(client):
    for page, asset_names in (("/docs", {"swagger-ui-bundle.js", "swagger-ui.css",
                                         "favicon-32x32.png", "/openapi.json"}),
                              ("/redoc", {"redoc.standalone.js", "/openapi.json"})):
        r = client.get(page)
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
        urls = _local_urls(r.text)
        assert {u.rsplit("/", 1)[-1] for u in urls} >= {a.rsplit("/", 1)[-1]
                                                         for a in asset_names}, urls
        for url in urls:
            got = client.get(url)
            assert got.status_code == 200 and len(got.content) > 500, url
    js = client.get("/docs/assets/swagger-ui/swagger-ui-bundle.js")
    assert "javascript" in js.headers["content-type"] and b"SwaggerUIBundle" in js.content
    css = client.get("/docs/assets/swagger-ui/swagger-ui.css")
    assert css.headers["content-type"].startswith("text/css")
    for licence in ("swagger-ui/LICENSE", "redoc/LICENSE"):
        assert client.get(f"/docs/assets/{licence}").status_code == 200
    assert client.get("/docs/assets/../api.py").status_code == 404
    assert client.get("/docs/assets/nothing.js").status_code == 404


# ------------------------------------------------------------------------- hardening (issue 11)
#: a JSON integer no float holds (1e310)
HUGE_INT = "1" + "0" * 310
JSON = {"content-type": "application/json"}
PD = "/theory/phase-diagram"


def only_problem(r: httpx.Response, status: int, field: str) -> dict:
    """The one problem of an error answer, checked: its status, its shape and its field."""
    assert r.status_code == status, r.text
    (problem,) = r.json()["detail"]
    assert set(problem) == PROBLEM_KEYS and problem["field"] == field, problem
    return problem


def test_numbers_beyond_the_float_range_are_422_naming_the_field(server, client):
    """Issue 11, item 2: a JSON number no float holds (an integer of 310 digits, 1e400) was a
    500 (mu), a 400 (beyond Python's 4300 digits) or "a valid number" refused; now one 422
    naming the field, wherever it is, body or query string."""
    before = db_counts(server)
    for raw, loc in [('{"mu": [%s]}' % HUGE_INT, ["body", "mu", "0"]),
                     ('{"eps": [0.5, -%s]}' % HUGE_INT, ["body", "eps", "1"]),
                     ('{"seed": %s}' % HUGE_INT, ["body", "seed"]),
                     ('{"seed": %s}' % ("9" * 5000), ["body", "seed"]),
                     ('{"n_particles": %s}' % HUGE_INT, ["body", "n_particles"]),
                     ('{"mu": [1e400]}', ["body", "mu", "0"]),
                     ('{"tau_max": -1e999}', ["body", "tau_max"])]:
        problem = only_problem(client.post("/sweeps", content=raw, headers=JSON), 422, loc[1])
        assert problem["loc"] == loc and "beyond the range of a number" in problem["msg"]
        assert problem["allowed"], problem
    for path, params, field in [("/theory/curve", {"mu": HUGE_INT}, "mu"),
                                ("/theory/asymptote", {"mu": "1e400"}, "mu"),
                                ("/theory/curve", {"n": HUGE_INT}, "n"),
                                ("/sweeps", {"offset": "9" * 5000}, "offset"),
                                ("/jobs/" + "9" * 5000, {}, "job_id")]:
        only_problem(client.get(path, params=params), 422, field)
    assert db_counts(server) == before


def test_a_chunked_body_over_the_cap_is_413(client):
    """Issue 11, item 7: a body without Content-Length is capped as it streams in (it was a
    400); one under the cap is read as any body."""
    def chunks(total: int):
        for _ in range(total // 8192):
            yield b" " * 8192

    r = client.post("/sweeps", content=chunks(1_600_000), headers=JSON)
    assert r.request.headers["transfer-encoding"] == "chunked"
    assert "bytes" in only_problem(r, 413, "body")["msg"]
    body = json.dumps(dict(SMALL, seed=1500)).encode()
    r = client.post("/sweeps", content=iter([body[:10], body[10:]]), headers=JSON)
    assert r.status_code == 201, r.text


def test_the_token_is_checked_before_the_body(server, client):
    """Issue 11, item 8: without a valid token every mutating request is a 401, whatever its
    body: malformed, invalid, beyond the float range, over the cap (declared or streamed)."""
    bodies = ['{"eps": [0.5', "[1, 2]", json.dumps({"eps": [7], "bogus": 1}),
              '{"mu": [%s]}' % HUGE_INT, json.dumps({"eps": [0.5] * 300_000})]
    before = db_counts(server)
    with server.client(token=False) as anon:
        for raw in bodies:
            only_problem(anon.post("/sweeps", content=raw, headers=JSON), 401, "authorization")
        streamed = (b" " * 8192 for _ in range(200))
        r = anon.post("/sweeps", content=streamed, headers=JSON)
        assert only_problem(r, 401, "authorization") and r.headers["www-authenticate"] == "Bearer"
        only_problem(anon.post("/jobs/999999/cancel"), 401, "authorization")  # not a 404
        assert anon.get("/health").json()["auth"] == "token"
    assert [client.post("/sweeps", content=raw, headers=JSON).status_code
            for raw in bodies] == [422, 422, 422, 422, 413]
    assert db_counts(server) == before


def test_an_empty_token_is_no_token_said_in_the_log_and_in_health(make_server):
    """Issue 11, item 8: ROUGHGAS_API_TOKEN="" (a compose file's ${ROUGHGAS_API_TOKEN:-}) needs
    no token, and the server says so at start, as a warning, and in /health (auth "none")."""
    s = make_server(workers=0, env={"ROUGHGAS_API_TOKEN": ""}).start()
    assert "WARNING ROUGHGAS_API_TOKEN is set but empty: authentication is OFF" in s.log()
    assert s.health()["auth"] == "none"
    with s.client() as c:
        post_sweep(c, SMALL)


def assert_storage_503(r: httpx.Response, cause: str, retry_after: str = "5") -> None:
    problem = only_problem(r, 503, "storage")
    assert problem["type"] == "storage_unavailable" and cause in problem["msg"], problem
    assert r.headers["retry-after"] == retry_after


def test_a_database_locked_beyond_the_busy_timeout_is_503(make_server):
    """Issue 11, item 6: another process holding the write lock beyond the busy timeout makes
    every write a 503 with Retry-After (reads go on); once it lets go, writes succeed."""
    s = make_server(workers=0, token=TOKEN, env={"ROUGHGAS_BUSY_TIMEOUT_S": "0.3",
                                                 "ROUGHGAS_RETRY_AFTER_S": "7"}).start()
    other = sqlite3.connect(s.db, isolation_level=None)
    other.execute("BEGIN IMMEDIATE")
    try:
        with s.client() as c:
            before = db_counts(s)
            for path, body in (("/sweeps", SMALL), ("/sweeps/1/cancel", None),
                               ("/jobs/1/cancel", None)):
                assert_storage_503(c.post(path, json=body), "locked beyond the busy timeout", "7")
            assert c.get("/sweeps").status_code == 200 and c.get("/health").status_code == 200
    finally:
        other.execute("ROLLBACK")
        other.close()
    assert db_counts(s) == before
    with s.client() as c:
        post_sweep(c, SMALL)
    assert "answered 503" in s.log() and "Traceback" not in s.log()


def test_a_full_disk_is_503_and_everything_resumes(make_server, small_disk, tmp_path):
    """Issue 11, item 6: a full disk (a real 1 MB tmpfs, filled) is a 503 for every write, with
    Retry-After; reads go on, and writes succeed once space returns."""
    s = make_server(db=small_disk / "rg.db", workers=0, token=TOKEN)
    s.log_path = tmp_path / "server.log"  # not on the full disk
    s.start()
    with s.client() as c:
        created = post_sweep(c, dict(SMALL, seed=1600))
        filler = fill(small_disk)
        assert_storage_503(c.post("/sweeps", json=dict(SMALL, seed=1601)), "the disk is full")
        r = c.post(f"/sweeps/{created['sweep']['id']}/cancel")
        assert r.status_code == 503 and r.headers["retry-after"] == "5"
        assert c.get(f"/sweeps/{created['sweep']['id']}").json()["state"] == "queued"
        filler.unlink()
        post_sweep(c, dict(SMALL, seed=1601))
        assert c.post(f"/sweeps/{created['sweep']['id']}/cancel").json()["state"] == "cancelled"
    assert "Traceback" not in s.log()


def test_a_read_only_database_is_503_for_writes(tmp_path):
    """Issue 11, item 6: a database opened read-only (mode=ro) refuses every write as a 503;
    the app reads from it as usual."""
    path = tmp_path / "rg.db"
    SQLiteStorage(path).close()
    app = create_app(Settings(db=str(path)), SQLiteStorage(path, read_only=True))
    with TestClient(app) as c:
        assert_storage_503(c.post("/sweeps", json=SMALL), "the database is read-only")
        assert c.get("/sweeps").json()["total"] == 0


def test_one_value_where_a_list_belongs_is_refused_as_the_schema_says(client):
    """Issue 11, item 9: the grid axes are arrays in the schema, and a single value is refused
    (it was silently taken as a list of one); an integral float for an integer field is the
    integer (JSON Schema's "integer" includes 3250.0), a fractional one is refused."""
    props = client.get("/openapi.json").json()["components"]["schemas"]["SweepRequest"][
        "properties"]
    for axis, value in (("eps", 0.5), ("mu", 0.1), ("beta0", 0.5), ("beta_min", -1.0),
                        ("cohesion", 0.0)):
        assert props[axis]["type"] == "array"
        r = client.post("/sweeps", json=dict(SMALL, **{axis: value}))
        assert only_problem(r, 422, axis)["type"] == "list_type"
    assert all(props[f]["type"] == "integer" for f in ("n_particles", "samples", "seed"))
    spec = post_sweep(client, dict(SMALL, n_particles=300.0, samples=24.0, seed=1700.0))[
        "sweep"]["spec"]
    assert (spec["n_particles"], spec["samples"]) == (300, 24) and spec["seed"] == 1700
    only_problem(client.post("/sweeps", json=dict(SMALL, samples=24.5)), 422, "samples")


def test_the_phase_diagram_is_capped_cached_and_bounded(make_server):
    """Issue 11, item 11: eps_points is capped (ROUGHGAS_MAX_PHASE_DIAGRAM_POINTS, 200), a
    diagram asked again is answered from the cache, and beyond ROUGHGAS_MAX_EXPENSIVE_REQUESTS
    diagrams computed at once (1 here) one more is a 503 at once while a cached one is answered."""
    s = make_server(workers=0, env={"ROUGHGAS_MAX_EXPENSIVE_REQUESTS": "1"}).start()
    with s.client() as c, s.client() as other:
        problem = only_problem(c.get(PD, params={"eps_points": 1000}), 422, "eps_points")
        assert "ROUGHGAS_MAX_PHASE_DIAGRAM_POINTS" in problem["msg"]
        assert problem["allowed"] == "integer in [2, 200]"
        query = {"beta0": 0.3, "eps_points": 200}
        t0 = time.monotonic()
        first = c.get(PD, params=query).json()
        computed = time.monotonic() - t0
        t0 = time.monotonic()
        assert c.get(PD, params=query).json() == first
        assert time.monotonic() - t0 < computed / 5
        answers: list[httpx.Response] = []
        slow = threading.Thread(target=lambda: answers.append(
            other.get(PD, params={"beta0": 0.4, "eps_points": 200})))
        slow.start()
        time.sleep(min(0.3, computed / 4))
        t0 = time.monotonic()
        busy = c.get(PD, params={"beta0": 0.5, "eps_points": 200})
        assert time.monotonic() - t0 < 1.0 and slow.is_alive()
        assert only_problem(busy, 503, "server")["type"] == "overloaded"
        assert busy.headers["retry-after"] == "1"
        assert c.get(PD, params=query).json() == first  # cached: answered under load
        slow.join()
        assert answers[0].status_code == 200 and len(answers[0].json()["eps"]) == 200


def _url(path: str, ids: dict[str, object]) -> str:
    return re.sub(r"\{(\w+)\}", lambda m: str(ids[m.group(1)]), path)


def _unusable(server, c: httpx.Client, method: str, path: str, url: str,
              body: dict | None) -> list[httpx.Response]:
    """The 503s a test can cause: a write while another process holds the lock beyond the busy
    timeout; a phase diagram while another one is being computed (one slot)."""
    if method == "post":
        other = sqlite3.connect(server.db, isolation_level=None)
        other.execute("BEGIN IMMEDIATE")
        try:
            return [c.request("POST", url, json=body)]
        finally:
            other.execute("ROLLBACK")
            other.close()
    if path != PD:
        return []
    with server.client() as slow_client:
        slow = threading.Thread(target=slow_client.get, args=(PD,),
                                kwargs={"params": {"beta0": 0.21, "eps_points": 200}})
        slow.start()
        time.sleep(0.2)
        answer = c.get(PD, params={"beta0": 0.22, "eps_points": 200})
        slow.join()
    return [answer]


def _provoked(server, c: httpx.Client, anon: httpx.Client, method: str, path: str,
              op: dict, ids: dict[str, object]) -> list[httpx.Response]:
    """The answers of one operation to everything that may go wrong: with and without the
    token, an id that does not exist, each parameter invalid, a body that is not the model or
    is over the cap (a body sent to an operation without one is not read), an unusable store."""
    # a body of the operation's own model: a sweep for POST /sweeps, the defaults ({}) otherwise
    url = _url(path, ids)
    body = None if "requestBody" not in op else (SMALL if path == "/sweeps" else {})

    def send(client: httpx.Client, to: str = url, **kw) -> httpx.Response:
        return client.request(method.upper(), to, **({"json": body} | kw))

    answers = [send(c), send(anon), send(c, _url(path, dict.fromkeys(ids, 999_999)))]
    if path.endswith("/boltzmann"):  # a DSMC job has no reference: it is one
        answers.append(send(c, _url(path, dict(ids, job_id=ids["dsmc_job_id"]))))
    for p in op.get("parameters", []):
        if p["in"] == "path":
            answers.append(send(c, _url(path, dict(ids, **{p["name"]: "not-a-value"}))))
        else:
            answers.append(send(c, params={p["name"]: "not-a-value"}))
    big = b" " * 2_000_000
    answers += ([send(c, content=b"[1]", headers=JSON), send(c, content=big, headers=JSON)]
                if body is not None else [send(c, content=big)])
    return answers + _unusable(server, c, method, path, url, body)


def _assert_documented(r: httpx.Response, where: str, responses: dict) -> None:
    """An answer whose code, body and headers the operation documents."""
    documented = responses.get(str(r.status_code))
    assert documented is not None, (where, r.status_code, r.text[:300])
    if r.status_code < 400:
        return
    schema = documented["content"]["application/json"]["schema"]
    detail = r.json()["detail"]
    if schema.get("$ref", "").endswith("/HTTPValidationError"):
        assert detail and all(set(p) == PROBLEM_KEYS for p in detail), (where, detail)
    else:
        assert schema["properties"]["detail"]["type"] == "string" and isinstance(detail, str)
    for header in documented.get("headers", {}):
        assert header.lower() in r.headers, (where, r.status_code, header)


def test_every_operation_documents_the_errors_it_answers(make_server):
    """Issue 11, item 9: walk the OpenAPI document and provoke, for every operation, what may
    go wrong: every answer's code is documented with its body model and headers, and every
    documented error is answered, but for the 503 of a read, which only an I/O error causes."""
    s = make_server(workers=0, token=TOKEN, env={"ROUGHGAS_BUSY_TIMEOUT_S": "0.3",
                                                 "ROUGHGAS_MAX_EXPENSIVE_REQUESTS": "1"}).start()
    with s.client() as c, s.client(token=False) as anon:
        doc = c.get("/openapi.json").json()
        assert set(doc["components"]["schemas"]["ValidationError"]["required"]) == PROBLEM_KEYS
        # an event-driven job and a DSMC one (POST /jobs/{id}/boltzmann's 409), never done
        created = post_sweep(c, dict(LONG, seed=1800, method=["edmd", "dsmc"]))
        c.post(f"/sweeps/{created['sweep']['id']}/cancel")
        ids = {"job_id": created["job_ids"][0], "sweep_id": created["sweep"]["id"],
               "dsmc_job_id": created["job_ids"][1]}
        for path, ops in doc["paths"].items():
            for method, op in ops.items():
                where = f"{method.upper()} {path}"
                answers = _provoked(s, c, anon, method, path, op, ids)
                for r in answers:
                    _assert_documented(r, where, op["responses"])
                answered = {r.status_code for r in answers if r.status_code >= 400}
                documented = {int(code) for code in op["responses"] if int(code) >= 400}
                unprovoked = {503} if method == "get" and path != PD else set()
                assert documented - answered <= unprovoked, (where, documented, answered)
    assert "Traceback" not in s.log()
