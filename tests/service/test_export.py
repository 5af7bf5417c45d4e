"""GET /sweeps/{id}/curves against a real server: the long format (one row per job and tau, every
job parameter a column, both theories, the deviation from the theory asked for) as Parquet,
CSV and JSON, read back and compared value by value with each job's own curve; the provenance
in the Parquet schema's metadata (versions, build, host, seeds, parameters, times); the jobs
that are not done left out and listed.  In process (TestClient), over a store whose SQLite
takes fewer bound parameters than the sweep has jobs: the curves read in chunks give the same
bytes as read one job at a time."""
from __future__ import annotations

import csv
import io
import json
import math
import socket
import time

import numpy as np
import pyarrow.parquet as pq
import pytest
from fastapi.testclient import TestClient

from roughgas_service import analysis, export
from roughgas_service.api import create_app
from roughgas_service.binding import kernel_version
from roughgas_service.models import SweepRequest
from roughgas_service.params import JOB_PARAMS, TIME_SETS, SweepParameters, scalar_type
from roughgas_service.routes.problems import SafeJSONResponse
from roughgas_service.runner import sample_times
from roughgas_service.settings import Settings
from roughgas_service.storage import JobResult, SQLiteStorage

from support.server import wait_for
from support.sweeps import LONG, SMALL, post_sweep, wait_job, wait_sweep

#: eps 0.9 x mu 0.2 and inf x cohesion 0 and 0.05 (no theory models it), 2 replicas: 8 jobs
SWEEP = dict(SMALL, eps=[0.9], mu=[0.2, "inf"], cohesion=[0.0, 0.05], replicas=2,
             histogram_taus=[1.0], seed=8101, label="export")
N_TAU = SMALL["samples"] + 1
#: the columns that hold strings or lists
#: the parameter columns that are not numbers (tc_mode, method, the sets of times)
NOT_NUMBERS = tuple(n for n in JOB_PARAMS if n in TIME_SETS or scalar_type(
    SweepParameters.model_fields[n]) not in (int, float))


@pytest.fixture(scope="module")
def exported(server):
    """The sweep, done; its jobs in grid order with their curves; the export time window and
    the three exports."""
    with server.client() as c:
        sid = post_sweep(c, SWEEP)["sweep"]["id"]
        wait_sweep(c, sid, 120)
        jobs = c.get(f"/sweeps/{sid}/jobs", params={"limit": 500}).json()["items"]
        curves = {j["id"]: c.get(f"/jobs/{j['id']}/curve").json() for j in jobs}
        t0 = time.time()
        out = {f: c.get(f"/sweeps/{sid}/curves", params={"format": f})
               for f in ("parquet", "csv", "json")}
        t1 = time.time()
        out["paper"] = c.get(f"/sweeps/{sid}/curves", params={"format": "parquet",
                                                               "theory": "paper"})
        health = c.get("/health").json()
    for r in out.values():
        assert r.status_code == 200, r.text
    return {"sweep": sid, "jobs": jobs, "curves": curves, "t0": t0, "t1": t1, "health": health,
            **out}


def table_of(response):
    return pq.read_table(io.BytesIO(response.content))


def as_float(v) -> float:
    return math.inf if v == "inf" else math.nan if v is None else float(v)


def same(a, b) -> bool:
    """Equal floats (NaN equal to NaN, null read as NaN)."""
    a, b = np.asarray([as_float(x) for x in a]), np.asarray([as_float(x) for x in b])
    return a.shape == b.shape and bool(np.all((a == b) | (np.isnan(a) & np.isnan(b))))


def test_parquet_rows_are_the_jobs_curves_with_their_parameters(exported):
    r = exported["parquet"]
    assert r.headers["content-type"] == "application/vnd.apache.parquet"
    assert "sweep-" in r.headers["content-disposition"]
    assert r.headers["x-roughgas-jobs-left-out"] == "0"
    table = table_of(r)
    jobs = exported["jobs"]
    assert table.num_rows == len(jobs) * N_TAU
    assert table.column_names[:4] == ["job_id", "point", "replica", "seed"]
    assert set(JOB_PARAMS) <= set(table.column_names)
    assert {"tau", "T", "R", "R_over_T", "collisions_per_particle", "T_paper", "R_paper",
            "T_consistent", "R_consistent", "T_deviation", "R_deviation"} <= set(table.column_names)
    d = table.to_pydict()
    for position, job in enumerate(jobs):  # the grid's order: replicas innermost
        rows = slice(position * N_TAU, (position + 1) * N_TAU)
        curve = exported["curves"][job["id"]]
        assert set(d["job_id"][rows]) == {job["id"]} and set(d["seed"][rows]) == {job["seed"]}
        assert set(d["point"][rows]) == {position // 2}
        assert set(d["replica"][rows]) == {position % 2}
        for name in JOB_PARAMS:
            want = job["params"][name]
            assert all(v == (math.inf if want == "inf" else want) for v in d[name][rows]), name
        assert d["tau"][rows] == curve["tau"]
        for k in ("T", "R", "collisions_per_particle"):
            assert d[k][rows] == curve["simulation"][k], k
        T, R = np.array(curve["simulation"]["T"]), np.array(curve["simulation"]["R"])
        assert np.allclose(d["R_over_T"][rows], R / T, rtol=1e-15, atol=0)
        for theory in ("paper", "consistent"):
            entry = curve["theory"][theory]
            for k in ("T", "R"):
                column = d[f"{k}_{theory}"][rows]
                if job["params"]["cohesion"] > 0:  # no theory models cohesion: null
                    assert entry.get(k) is None and set(column) == {None}
                else:
                    assert same(column, entry[k]), (theory, k)
        if job["params"]["cohesion"] == 0:  # the deviation from the default theory: consistent
            th = np.array([as_float(x) for x in curve["theory"]["consistent"]["T"]])
            dev = np.array([as_float(x) for x in d["T_deviation"][rows]])
            ok = th > 0
            assert np.allclose(dev[ok], T[ok] / th[ok] - 1, rtol=1e-12, atol=1e-15)
            assert np.isnan(dev[~ok]).all()
        else:
            assert set(d["T_deviation"][rows]) == {None}
    assert {v for v in d["mu"]} == {0.2, math.inf}


def test_the_deviation_follows_the_theory_asked_for(exported):
    paper, consistent = table_of(exported["paper"]), table_of(exported["parquet"])
    assert paper.column("T_paper") == consistent.column("T_paper")
    assert paper.column("T_consistent") == consistent.column("T_consistent")  # both always
    rows = [i for i, c in enumerate(consistent.column("cohesion").to_pylist()) if c == 0]
    T = np.array(consistent.column("T").to_pylist())[rows]
    th = np.array([as_float(x) for x in consistent.column("T_paper").to_pylist()])[rows]
    dev = np.array([as_float(x) for x in paper.column("T_deviation").to_pylist()])[rows]
    ok = th > 0
    assert np.allclose(dev[ok], T[ok] / th[ok] - 1, rtol=1e-12, atol=1e-15)
    prov = json.loads(paper.schema.metadata[b"roughgas"])
    assert prov["theory"] == "paper"
    assert not np.allclose(dev[ok], np.array([as_float(x) for x in consistent.column(
        "T_deviation").to_pylist()])[rows][ok])  # the two theories differ


def test_parquet_metadata_carries_the_provenance(exported):
    table = table_of(exported["parquet"])
    prov = json.loads(table.schema.metadata[b"roughgas"])
    health, jobs = exported["health"], exported["jobs"]
    assert prov["theory"] == "consistent"
    assert prov["roughgas_version"] == health["version"]
    assert prov["kernel_version"] == health["kernel_version"]
    assert prov["kernel_build"] == health["kernel_build"]
    assert prov["host"] == socket.gethostname()
    assert exported["t0"] <= prov["exported_at"] <= exported["t1"]
    sweep = prov["sweep"]
    assert sweep["id"] == exported["sweep"] and sweep["seed"] == SWEEP["seed"]
    assert sweep["label"] == "export" and sweep["replicas"] == 2 and sweep["n_jobs"] == 8
    assert sweep["spec"]["mu"] == [0.2, "inf"] and sweep["spec"]["cohesion"] == [0.0, 0.05]
    assert prov["left_out"] == []
    assert [p["job_id"] for p in prov["jobs"]] == [j["id"] for j in jobs]
    for p, job in zip(prov["jobs"], jobs):
        for key in ("seed", "kernel_version", "created_at", "started_at", "finished_at",
                    "identity", "attempts", "state"):
            assert p[key] == job[key], key
        assert p["kernel_build"] == job["summary"]["run"]["kernel_build"] == health["kernel_build"]
        assert p["worker"] == job["summary"]["run"]["worker"]
        assert socket.gethostname() in p["worker"]
        assert job["created_at"] <= job["started_at"] <= job["finished_at"] <= prov["exported_at"]
    assert len({p["seed"] for p in prov["jobs"]}) == 2  # two replicas' seeds at every point


def test_csv_and_json_hold_the_same_table(exported):
    table = table_of(exported["parquet"]).to_pydict()
    r = exported["csv"]
    assert r.headers["content-type"].startswith("text/csv")
    first, rest = r.text.split("\n", 1)
    assert first.startswith("# roughgas: ")
    assert json.loads(first[len("# roughgas: "):])["jobs"] == json.loads(
        table_of(exported["parquet"]).schema.metadata[b"roughgas"])["jobs"]
    rows = list(csv.DictReader(io.StringIO(rest)))
    assert len(rows) == len(table["tau"]) and list(rows[0]) == list(table)
    for name in ("tau", "T", "R", "R_over_T", "T_consistent", "R_paper", "T_deviation", "mu"):
        assert same([None if v == "" else v for v in (row[name] for row in rows)],
                    table[name]), name
    assert [int(row["job_id"]) for row in rows] == table["job_id"]
    assert {row["tc_mode"] for row in rows} == {"smooth"}
    assert {row["method"] for row in rows} == {"edmd"}
    assert {row["histogram_taus"] for row in rows} == {"[1.0]"}
    body = exported["json"].json()
    assert body["sweep_id"] == exported["sweep"] and body["theory"] == "consistent"
    assert body["n_rows"] == len(table["tau"]) and list(body["columns"]) == list(table)
    for name, values in table.items():
        assert (same(body["columns"][name], values) if name not in NOT_NUMBERS
                else body["columns"][name] == values), name
    assert body["provenance"]["jobs"] == json.loads(
        table_of(exported["parquet"]).schema.metadata[b"roughgas"])["jobs"]


def test_jobs_not_done_are_left_out_and_listed(client):
    """409 while no job of the sweep is done (a job of seconds, asked for at once); a sweep of
    a short job (eps 0.5 cools within a few collisions per particle) and a long one (eps
    0.999): the done one exported, the long one, cancelled, listed under left_out."""
    lone = post_sweep(client, dict(LONG, seed=8201))
    early = client.get(f"/sweeps/{lone['sweep']['id']}/curves")
    assert early.status_code == 409 and "no done job" in early.json()["detail"]
    assert client.post(f"/sweeps/{lone['sweep']['id']}/cancel").json()["changed"] is True
    out = post_sweep(client, dict(LONG, eps=[0.999, 0.5], seed=8202))
    sid, (slow, fast) = out["sweep"]["id"], out["job_ids"]
    wait_job(client, fast, lambda j: j["state"] == "done", 120, "the short job done")
    assert client.get(f"/jobs/{slow}").json()["state"] in ("queued", "running")
    assert client.post(f"/sweeps/{sid}/cancel").json()["changed"] is True
    wait_for(lambda: client.get(f"/jobs/{slow}").json()["state"] == "cancelled", 10,
             what="the long job cancelled")
    r = client.get(f"/sweeps/{sid}/curves", params={"format": "parquet"})
    assert r.status_code == 200 and r.headers["x-roughgas-jobs-left-out"] == "1"
    table = pq.read_table(io.BytesIO(r.content))
    assert set(table.column("job_id").to_pylist()) == {fast}
    assert set(table.column("point").to_pylist()) == {1}  # the second point of the grid
    prov = json.loads(table.schema.metadata[b"roughgas"])
    assert prov["left_out"] == [{"job_id": slow, "point": 0, "replica": 0, "state": "cancelled"}]
    assert [p["job_id"] for p in prov["jobs"]] == [fast]


def test_unknown_sweep_and_bad_format(client):
    assert client.get("/sweeps/999999/curves").status_code == 404
    r = client.get("/sweeps/1/curves", params={"format": "xlsx"})
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "format"
    r = client.get("/sweeps/1/curves", params={"theory": "other"})
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "theory"


# ------------------------------------------------------------------------- in chunks, in process
#: bound parameters a statement may take in the store below: fewer than the sweep has jobs
MAX_VARIABLES = 50


def store_sweep(store: SQLiteStorage, body: dict) -> list[int]:
    """Store the sweep of ``body`` as POST /sweeps would; its job ids in grid order."""
    req = SweepRequest(**body)
    return store.create_sweep(req.model_dump(mode="json"), req.seed, 0,
                              req.expand(Settings(), kernel_version())).job_ids


def complete_as_a_worker(store: SQLiteStorage, job, rng: np.random.Generator) -> None:
    """Store a curve for the claimed ``job`` the way the worker stores one (both theories on its
    grid beside it, analysis.theory_columns), T and R within a few per cent of the consistent
    theory's."""
    p = job.params
    tau = sample_times(p["tau_min"], p["tau_max"], p["samples"])
    theory = analysis.cached_theory_curves(p, tau)
    noise = 1 + 0.02 * rng.standard_normal((2, tau.size))
    curve = {"tau": tau, "T": theory["consistent"]["T"] * noise[0],
             "R": theory["consistent"]["R"] * noise[1],
             "collisions_per_particle": tau * 0.6, **analysis.theory_columns(theory)}
    assert store.complete(job.id, "w", JobResult(curves=curve))


def one_job_at_a_time(store: SQLiteStorage, sweep_id: int, fmt: str, theory: str,
                      context: dict) -> bytes:
    """The body GET /sweeps/{id}/curves answered when it read the curves with one get_curve per
    job (before they were read in chunks)."""
    sweep = store.get_sweep(sweep_id)
    jobs, _ = store.list_sweep_jobs(sweep_id, limit=sweep.n_jobs)
    curves = {j.id: c for j in jobs if j.state == "done"
              and (c := store.get_curve(j.id)) is not None}
    table = export.curves_table(sweep, jobs, curves, theory, context)
    if fmt == "parquet":
        return export.parquet_bytes(table)
    if fmt == "csv":
        return export.csv_text(table).encode()
    return SafeJSONResponse({"sweep_id": sweep_id, "theory": theory,
                             **export.json_columns(table)}).body


def test_curves_read_in_chunks_are_the_bytes_read_one_job_at_a_time(tmp_path, monkeypatch):
    """A sweep of 120 jobs (3 eps x 2 mu x 20 replicas) over a store that binds at most 50
    values a statement, so its curves are read in three chunks: the three formats and both
    theories give the same bytes as one get_curve per job, with the jobs of an earlier sweep
    (smaller ids) at the end of the grid, and a failed and two queued jobs left out."""
    store = SQLiteStorage(tmp_path / "rg.db", max_variables=MAX_VARIABLES)
    common = dict(mu=[0.2, "inf"], beta0=[0.5], n_particles=200, tau_max=20.0, samples=8,
                  replicas=20, seed=5)
    earlier = store_sweep(store, dict(common, eps=[0.7]))
    ids = store_sweep(store, dict(common, eps=[0.9, 0.8, 0.7], label="chunks"))
    assert ids[80:] == earlier and min(ids) == earlier[0]  # job ids not in the grid's order
    assert len(ids) > 2 * MAX_VARIABLES
    rng = np.random.default_rng(11)
    failed, queued = ids[3], {ids[50], ids[99]}
    while (job := store.claim("w", 60.0)) is not None:
        if job.id == failed:
            store.fail(job.id, "w", "a failure of the test")
        elif job.id not in queued:
            complete_as_a_worker(store, job, rng)
    for job_id in queued:  # handed back to the queue once every other job is claimed
        assert store.release(job_id, "w") and store.get_job(job_id).state == "queued"
    context = export.server_context()  # one export time for both
    monkeypatch.setattr(export, "server_context", lambda: context)
    sweep_id = store.get_job(ids[0]).sweep_ids[-1]
    with TestClient(create_app(Settings(db=str(tmp_path / "rg.db")), store)) as c:
        for fmt in ("json", "csv", "parquet"):
            for theory in analysis.THEORIES:
                r = c.get(f"/sweeps/{sweep_id}/curves", params={"format": fmt, "theory": theory})
                assert r.status_code == 200, r.text
                assert r.headers["x-roughgas-jobs-left-out"] == "3"
                assert r.content == one_job_at_a_time(store, sweep_id, fmt, theory, context), \
                    (fmt, theory)
    table = pq.read_table(io.BytesIO(r.content))  # the last: parquet
    assert table.num_rows == 117 * 9
    assert list(dict.fromkeys(table.column("job_id").to_pylist())) == [
        i for i in ids if i != failed and i not in queued]
    store.close()
