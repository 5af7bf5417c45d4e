"""SQLiteStorage: schema and migrations, dedup by identity, the queue (claim atomicity across
processes, leases, attempts), cancellation, results."""
from __future__ import annotations

import json
import math
import multiprocessing as mp
import sqlite3
import time

import numpy as np
import pytest

from roughgas_service import storage as st
from roughgas_service.jobs import JobSpec
from roughgas_service.storage import Histogram, JobResult, Snapshot, SQLiteStorage, Storage

P = {"n_particles": 300, "volume_fraction": 0.101, "q": 0.4, "eps": 0.9, "mu": 0.1,
     "beta0": 0.5, "beta_min": -1.0, "cohesion": 0.0, "t_c": 1e-5, "tc_mode": "smooth",
     "equilibration": 20.0, "tau_min": 0.01, "tau_max": 10.0, "samples": 10,
     "histogram_taus": [], "histogram_bins": 10, "snapshot_taus": []}


def spec(i: int = 0, seed: int = 1, **kw) -> JobSpec:
    return JobSpec(params=dict(P, eps=0.5 + i / 1000, **kw), seed=seed, kernel_version="0.1.0")


@pytest.fixture
def db(tmp_path):
    s = SQLiteStorage(tmp_path / "sub" / "rg.db")
    yield s
    s.close()


def test_protocol_wal_and_busy_timeout(db, tmp_path):
    assert isinstance(db, Storage)
    conn = db._conn()
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert conn.execute("PRAGMA busy_timeout").fetchone()[0] == 10_000
    assert db.schema_version == st.SCHEMA_VERSION == 2
    assert (tmp_path / "sub" / "rg.db").exists()


def test_migrates_a_version_1_database(tmp_path):
    path = tmp_path / "old.db"
    conn = sqlite3.connect(path, isolation_level=None)
    assert st.migrate(conn, target=1) == 1
    now = time.time()
    conn.execute("INSERT INTO sweeps (created_at, spec, seed, priority, cancelled, n_jobs) "
                 "VALUES (?, '{}', 1, 7, 0, 1)", (now,))
    conn.execute("INSERT INTO jobs (identity, param_hash, params, seed, kernel_version, state, "
                 "created_at, updated_at) VALUES ('abc', 'h', ?, 1, '0.1.0', 'queued', ?, ?)",
                 (json.dumps(P), now, now))
    conn.execute("INSERT INTO sweep_jobs VALUES (1, 0, 1, 0)")
    cols = [r[1] for r in conn.execute("PRAGMA table_info(jobs)")]
    assert "priority" not in cols
    conn.close()

    s = SQLiteStorage(path)
    assert s.schema_version == 2
    job = s.get_job(1)
    assert job.priority == 7 and job.state == "queued" and job.sweep_ids == [1]  # backfilled
    assert s.get_snapshots(1) == [] and s.workers_alive(10) == []
    assert s.claim("w", 5.0).id == 1
    versions = [r[0] for r in s._conn().execute("SELECT version FROM schema_version ORDER BY 1")]
    assert versions == [1, 2]
    s.close()
    assert SQLiteStorage(path).schema_version == 2  # idempotent


def test_newer_schema_is_refused(tmp_path):
    s = SQLiteStorage(tmp_path / "x.db")
    s._conn().execute("INSERT INTO schema_version VALUES (99, 0)")
    s.close()
    with pytest.raises(RuntimeError, match="newer"):
        SQLiteStorage(tmp_path / "x.db")


def test_dedup_force_and_reuse_rules(db):
    a = db.create_sweep({"x": 1}, 1, 0, [spec(0), spec(1)])
    assert (a.new, a.reused) == (2, 0)
    b = db.create_sweep({"x": 1}, 1, 5, [JobSpec(x.params, x.seed, x.kernel_version, 5)
                                         for x in (spec(0), spec(1), spec(2))])
    assert (b.new, b.reused) == (1, 2) and b.job_ids[:2] == a.job_ids
    assert db.get_job(a.job_ids[0]).priority == 5  # raised by the reusing sweep
    assert db.get_job(a.job_ids[0]).sweep_ids == [a.sweep.id, b.sweep.id]
    c = db.create_sweep({"x": 1}, 1, 0, [spec(0)], force=True)
    assert c.new == 1 and c.job_ids[0] not in a.job_ids
    db.cancel_job(c.job_ids[0])
    # the newest non-failed, non-cancelled job with the identity is reused
    d = db.create_sweep({}, 1, 0, [spec(0)])
    assert d.reused == 1 and d.job_ids == [a.job_ids[0]]
    assert db.counts()["jobs"] == 4


def test_sweep_state_counts_and_pagination(db):
    ids = [db.create_sweep({"label": f"s{i}"}, i, 0, [spec(10 * i), spec(10 * i + 1)]).sweep.id
           for i in range(5)]
    items, total = db.list_sweeps(limit=2, offset=1)
    assert total == 5 and [s.id for s in items] == ids[1:3]
    assert all(s.state == "queued" and s.counts["queued"] == 2 for s in items)
    job = db.claim("w1", 30.0)
    assert db.get_sweep(ids[0]).state == "running"
    db.renew(job.id, "w1", 30.0, 1.0, 10)  # tau_max = 10: progress ln 2 / ln 11 of one job
    assert db.get_sweep(ids[0]).progress == pytest.approx(math.log(2) / math.log(11) / 2)
    assert db.complete(job.id, "w1", JobResult(curves={"tau": np.zeros(2)}))
    assert db.list_sweeps(state="running")[1] == 1
    assert db.list_sweeps(state="queued")[1] == 4
    db.cancel_sweep(ids[1])
    assert db.get_sweep(ids[1]).state == "cancelled"
    assert db.list_sweeps(state="cancelled")[0][0].id == ids[1]
    jobs, total = db.list_sweep_jobs(ids[0], limit=1, offset=1)
    assert total == 2 and len(jobs) == 1 and jobs[0].sweep_ids == [ids[0]]
    assert db.list_sweep_jobs(ids[0], state="done")[1] == 1
    assert db.get_sweep(999) is None and db.get_job(999) is None and db.cancel_sweep(999) is None


def test_cancel_sweep_spares_jobs_shared_with_a_live_sweep(db):
    a = db.create_sweep({}, 1, 0, [spec(0), spec(1)])
    b = db.create_sweep({}, 1, 0, [spec(1)])
    db.cancel_sweep(a.sweep.id)
    assert db.get_job(a.job_ids[0]).state == "cancelled"
    assert db.get_job(a.job_ids[1]).state == "queued"  # still wanted by sweep b
    db.cancel_sweep(b.sweep.id)
    assert db.get_job(a.job_ids[1]).state == "cancelled"


def test_lease_renew_complete_only_by_owner(db):
    ids = db.create_sweep({}, 1, 0, [spec(0)]).job_ids
    assert db.claim("w1", 30.0, kernel_version="9.9") is None  # other kernel versions only
    job = db.claim("w1", 30.0, kernel_version="0.1.0")
    assert job.id == ids[0] and job.state == "running" and job.lease_owner == "w1"
    assert db.claim("w2", 30.0) is None
    assert db.renew(job.id, "w1", 30.0, 2.5, 100) == "ok"
    assert db.get_job(job.id).progress_tau == 2.5
    assert db.renew(job.id, "w2", 30.0, 3.0, 200) == "lost"
    assert not db.complete(job.id, "w2", JobResult(curves={"tau": np.zeros(3)}))
    db.cancel_job(job.id)
    assert db.renew(job.id, "w1", 30.0, 3.0, 200) == "cancelled"
    assert not db.complete(job.id, "w1", JobResult(curves={"tau": np.zeros(3)}))
    assert db.get_curve(job.id) is None and db.get_job(job.id).state == "cancelled"


def test_changed_hints_at_commits_by_others(db, tmp_path):
    other = SQLiteStorage(tmp_path / "sub" / "rg.db")
    assert db.changed() is True  # the first time: nothing known yet
    assert db.changed() is False
    db.heartbeat("me")  # this thread's own writes do not count
    assert db.changed() is False
    other.create_sweep({}, 1, 0, [spec(0)])
    assert db.changed() is True and db.changed() is False
    db.claim("w1", 30.0)
    other.get_job(1)  # reads do not count either
    assert db.changed() is False
    other.close()


def test_expired_lease_requeues_then_fails_after_three_attempts(db):
    jid = db.create_sweep({}, 1, 0, [spec(0)]).job_ids[0]
    for attempt in range(3):
        job = db.claim(f"w{attempt}", 0.05)
        assert job is not None and job.id == jid and job.attempts == attempt
        db.renew(jid, f"w{attempt}", 0.05, 1.5, 10)
        time.sleep(0.1)
        assert db.requeue_expired() == 1
        job = db.get_job(jid)
        assert job.attempts == attempt + 1
        assert "expired at tau 1.5" in job.error and f"w{attempt}" in job.error
    assert job.state == "failed" and job.finished_at is not None
    assert db.claim("w9", 1.0) is None
    assert db.renew(jid, "w2", 1.0, 2.0, 20) == "lost"


def test_fail_retry_release(db):
    a, b = db.create_sweep({}, 1, 0, [spec(0), spec(1)]).job_ids
    job = db.claim("w", 30.0)
    assert db.fail(job.id, "w", "boom", retry=True) == "queued"
    assert db.get_job(a).attempts == 1 and db.get_job(a).error == "boom"
    job = db.claim("w", 30.0)
    assert job.id == a and db.fail(a, "w", "kernel error", retry=False) == "failed"
    assert db.fail(a, "w", "again") is None
    job = db.claim("w", 30.0)
    assert job.id == b and db.release(b, "w")
    assert db.get_job(b).state == "queued" and db.get_job(b).attempts == 0


def test_priority_order(db):
    low = db.create_sweep({}, 1, -5, [JobSpec(dict(P), 1, "0.1.0", priority=-5)]).job_ids[0]
    high = db.create_sweep({}, 1, 5, [JobSpec(dict(P, eps=0.3), 1, "0.1.0", priority=5)]).job_ids[0]
    assert db.claim("w", 30).id == high and db.claim("w", 30).id == low


def test_results_round_trip(db):
    jid = db.create_sweep({}, 1, 0, [spec(0)]).job_ids[0]
    db.claim("w", 30.0)
    rng = np.random.default_rng(0)
    curves = {"tau": np.linspace(0, 1, 5), "T": rng.random(5)}
    v, w = rng.normal(size=(2, 7, 3))
    hist = Histogram(1.0, "ln_w", np.linspace(0, 1, 4), np.array([1.0, 2.0, 3.0]), 2)
    summary = {"final": {"T": 0.5, "ratio": math.inf, "x": math.nan}}
    assert db.complete(jid, "w", JobResult(curves, [hist], [Snapshot(1.0, v, w)], summary))
    got = db.get_curve(jid)
    np.testing.assert_array_equal(got["T"], curves["T"])
    h = db.get_histograms(jid)[0]
    assert h.quantity == "ln_w" and h.excluded == 2 and list(h.counts) == [1, 2, 3]
    s = db.get_snapshots(jid)[0]
    np.testing.assert_array_equal(s.v, v)
    np.testing.assert_array_equal(s.w, w)
    job = db.get_job(jid)
    assert job.state == "done" and job.summary["final"]["ratio"] == "inf"


def _claimer(path: str, worker: str, ready, go, out) -> None:
    s = SQLiteStorage(path)
    got = []
    ready.put(worker)
    go.wait(60)
    while True:
        job = s.claim(worker, 60.0)
        if job is None:
            break
        got.append(job.id)
        time.sleep(0.002)
        s.complete(job.id, worker, JobResult(curves={"tau": np.zeros(1)}))
    out.put((worker, got))
    s.close()


def test_claim_is_atomic_across_processes(tmp_path):
    path = str(tmp_path / "q.db")
    s = SQLiteStorage(path)
    n = 120
    ids = s.create_sweep({}, 1, 0, [spec(i) for i in range(n)]).job_ids
    ctx = mp.get_context("spawn")
    ready, out, go = ctx.Queue(), ctx.Queue(), ctx.Event()
    procs = [ctx.Process(target=_claimer, args=(path, f"p{i}", ready, go, out))
             for i in range(4)]
    for p in procs:
        p.start()
    for _ in procs:  # every process has imported and opened the database
        ready.get(timeout=120)
    go.set()
    results = [out.get(timeout=120) for _ in procs]
    for p in procs:
        p.join(30)
    claimed = [j for _, got in results for j in got]
    assert sorted(claimed) == sorted(ids)  # every job exactly once
    assert sum(1 for _, got in results if got) >= 2  # really concurrent
    assert s.queue_depth()["done"] == n
    s.close()


def test_workers_heartbeat(db):
    db.heartbeat("w1", None)
    db.heartbeat("w1", 5)
    alive = db.workers_alive(10.0)
    assert [w.id for w in alive] == ["w1"] and alive[0].job_id == 5
    assert db.workers_alive(-1.0) == []
    db.remove_worker("w1")
    assert db.workers_alive(10.0) == []
