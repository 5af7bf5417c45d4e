"""SQLiteStorage: dedup by identity, the queue (claim atomicity across processes, leases,
attempts), cancellation, results, the sweep state in SQL against its pure rule, expiring worker
rows, and StorageUnavailable on a full disk, a read-only database and a held lock.  The schema
and its migrations are tested in test_schema.py."""
from __future__ import annotations

import errno
import itertools
import math
import multiprocessing as mp
import sqlite3
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from roughgas_service import storage as st
from roughgas_service.binding import kernel_version
from roughgas_service.jobs import JOB_STATES, JobSpec, sweep_state
from roughgas_service.models import SweepRequest
from roughgas_service.settings import Settings
from roughgas_service.storage import (Catalog, Histogram, JobQueue, JobResult, Snapshot,
                                      SQLiteStorage, StorageUnavailable)
from roughgas_service.storage.sqlite import SWEEP_STATE_SQL
from roughgas_service.worker import Worker

from support.interfaces import Only
from support.storage import BODY, P, TINY, raw_rows, spec

@pytest.fixture
def db(tmp_path):
    s = SQLiteStorage(tmp_path / "sub" / "rg.db")
    yield s
    s.close()


def test_protocol_wal_and_busy_timeout(db, tmp_path):
    assert isinstance(db, JobQueue) and isinstance(db, Catalog)
    conn = db._conn()
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert conn.execute("PRAGMA busy_timeout").fetchone()[0] == 10_000
    assert db.schema_version == st.SCHEMA_VERSION == 4
    assert (tmp_path / "sub" / "rg.db").exists()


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
    assert sum(db.queue_depth().values()) == 4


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


def test_lists_of_ids_are_bound_in_chunks_under_the_variable_limit(tmp_path):
    """A store that binds at most 12 values a statement (max_variables): an IN list of 13 is
    refused, yet each read of a list of ids answers for more (a sweep's 30 jobs with their
    sweeps, a search, 15 sweeps with their progress, curves in the order asked for)."""
    s = SQLiteStorage(tmp_path / "rg.db", max_variables=12)
    with pytest.raises(sqlite3.OperationalError, match="too many SQL variables"):
        s._conn().execute(f"SELECT id FROM jobs WHERE id IN ({','.join('?' * 13)})", [1] * 13)
    ids = s.create_sweep({"label": "30"}, 1, 0, [spec(i) for i in range(30)]).job_ids
    sweeps = [s.create_sweep({"label": f"#{k}"}, 1, 0, [spec(k)]).sweep.id for k in range(14)]
    assert [j.id for j in s.list_sweep_jobs(1, limit=100)[0]] == ids
    assert [j.sweep_ids for j in s.list_sweep_jobs(1, limit=100)[0]] == [
        [1, sweeps[k]] for k in range(14)] + [[1]] * 16  # the first 14 reused by one each
    assert [j.id for j in s.find_jobs(limit=100)[0]] == ids
    for k in range(30):
        job = s.claim("w", 30.0)
        if k % 3:
            s.renew(job.id, "w", 30.0, 1.0, 10)  # tau_max 10: ln 2 / ln 11 of the way
        else:
            assert s.complete(job.id, "w", JobResult(curves={
                "tau": np.arange(3.0) + k, "T": np.full(3, k), "R": np.zeros(3)}))
    listed, n = s.list_sweeps(limit=100)
    assert n == 15 and [x.id for x in listed] == [1, *sweeps]
    assert [x.progress for x in listed[1:]] == pytest.approx(
        [1.0 if k % 3 == 0 else math.log(2) / math.log(11) for k in range(14)])
    asked = ids[::-1] + [ids[0], 10**6]  # backwards, one id twice and one with no curve
    curves = s.get_curves(asked, names=("T", "tau"))
    done = [i for i in ids[::-1] if (i - ids[0]) % 3 == 0]
    assert list(curves) == done and all(sorted(c) == ["T", "tau"] for c in curves.values())
    assert all(np.array_equal(curves[i]["T"], s.get_curve(i)["T"]) for i in done)
    assert list(s.get_curves(asked)) == done and s.get_curves([]) == {}
    s.close()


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


# ------------------------------------------------------------------------- the interfaces
def test_the_worker_runs_a_job_through_the_job_queue_alone(db):
    req = SweepRequest(n_particles=32, tau_min=0.1, tau_max=2.0, samples=4, equilibration=1.0,
                       eps=[0.9], mu=[0.1])
    (jid,) = db.create_sweep({}, 1, 0, req.expand(Settings(), kernel_version())).job_ids
    queue = Only(db, JobQueue)
    with pytest.raises(AttributeError, match="JobQueue"):
        queue.get_job  # noqa: B018  (the view really hides the Catalog)
    assert Worker(queue, Settings(lease_s=10.0), "w").run_forever(max_jobs=1) == 1
    assert db.get_job(jid).state == "done" and db.get_curve(jid)["tau"][-1] == 2.0


def test_sweep_state_in_sql_agrees_with_the_pure_rule(db):
    """list_sweeps filters by SWEEP_STATE_SQL, the records show jobs.sweep_state: equal on every
    combination of zero and non-zero counts (all the rule looks at), and with counts of 2."""
    columns = ", ".join(f"? AS n_{state}" for state in JOB_STATES)
    conn = db._conn()
    cases = 0
    for values in itertools.product(range(3), repeat=len(JOB_STATES)):
        counts = dict(zip(JOB_STATES, values))
        for cancelled in (0, 1):
            (sql,) = conn.execute(
                f"SELECT {SWEEP_STATE_SQL} FROM (SELECT {columns}, ? AS n_total, ? AS cancelled)",
                (*values, sum(values), cancelled)).fetchone()
            assert sql == sweep_state(counts, bool(cancelled)), (counts, cancelled)
            cases += 1
    assert cases == 2 * 3 ** 5


def test_sweep_records_and_the_state_filter_agree(db):
    sweeps = [db.create_sweep({}, 1, 0, [spec(10 * i), spec(10 * i + 1)]).sweep.id
              for i in range(5)]
    db.claim("w", 30.0)  # a job of sweep 0 runs
    db.fail(db.claim("w", 30.0).id, "w", "boom")  # the other one fails: sweep 0 runs
    job = db.claim("w", 30.0)  # sweep 1: one done, one failed
    db.complete(job.id, "w", JobResult(curves={"tau": np.zeros(1)}))
    db.fail(db.claim("w", 30.0).id, "w", "boom")
    db.cancel_sweep(sweeps[2])
    job = db.claim("w", 30.0)  # sweep 3: one done, one queued
    db.complete(job.id, "w", JobResult(curves={"tau": np.zeros(1)}))
    states = {s.id: s.state for s in db.list_sweeps()[0]}
    assert states == dict(zip(sweeps, ["running", "failed", "cancelled", "running", "queued"]))
    for state in JOB_STATES:
        assert {s.id for s in db.list_sweeps(state=state)[0]} == \
            {i for i, st_ in states.items() if st_ == state}


# ------------------------------------------------------------------------- workers
def test_rows_of_dead_workers_expire(tmp_path):
    path = tmp_path / "w.db"
    s = SQLiteStorage(path, worker_expiry_s=0.2)
    s.heartbeat("dead", None)
    time.sleep(0.3)
    s.heartbeat("alive", None)  # every heartbeat deletes the rows unseen for worker_expiry_s
    assert [w.id for w in s.workers_alive(3600.0)] == ["alive"]
    assert raw_rows(path, "SELECT id FROM workers") == [("alive",)]
    s.heartbeat("dead", 3)  # a worker deleted by mistake comes back at its next heartbeat
    assert [(w.id, w.job_id) for w in s.workers_alive(3600.0)] == [("alive", None), ("dead", 3)]
    assert st.sqlite.WORKER_EXPIRY_S >= 10 * Settings().lease_s  # the default: many leases
    s.close()


# ------------------------------------------------------------------------- an unusable store
@pytest.fixture
def small_disk(tmp_path):
    """A real 1 MB file system (tmpfs), unmounted at the end."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    try:
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt)],
                           capture_output=True, text=True, timeout=30)
    except FileNotFoundError:
        pytest.skip("no mount command: the full-disk test mounts a 1 MB tmpfs")
    if r.returncode != 0:
        pytest.skip(f"cannot mount a 1 MB tmpfs (needs root with CAP_SYS_ADMIN): {r.stderr.strip()}")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], capture_output=True, timeout=30)


def fill(folder: Path) -> Path:
    """Write a file until the file system is full."""
    filler = folder / "filler"
    with open(filler, "wb", buffering=0) as f:
        with pytest.raises(OSError) as full:
            while True:
                f.write(b"\0" * 4096)
    assert full.value.errno == errno.ENOSPC
    return filler


def table_sizes(path) -> dict[str, int]:
    return {t: raw_rows(path, f"SELECT COUNT(*) FROM {t}")[0][0]
            for t in ("sweeps", "jobs", "sweep_jobs", "curves", "histograms", "snapshots",
                      "workers")}


def write_calls(s: SQLiteStorage, job_id: int, other_id: int, sweep_id: int) -> dict:
    """Every write of both interfaces, on a running job (job_id, held by "w"), a queued job and
    a sweep."""
    result = JobResult(curves={"tau": np.linspace(0.0, 1.0, 50)}, summary={"final": {"T": 1.0}})
    return {
        "create_sweep": lambda: s.create_sweep({"label": "x"}, 9, 0, [spec(500)]),
        "cancel_sweep": lambda: s.cancel_sweep(sweep_id),
        "cancel_job": lambda: s.cancel_job(other_id),
        "claim": lambda: s.claim("w2", 30.0),
        "renew": lambda: s.renew(job_id, "w", 30.0, 1.0, 10),
        "complete": lambda: s.complete(job_id, "w", result),
        "fail": lambda: s.fail(job_id, "w", "boom", retry=True),
        "release": lambda: s.release(job_id, "w"),
        "requeue_expired": lambda: s.requeue_expired(now=time.time() + 3600.0),
        "heartbeat": lambda: s.heartbeat("w", job_id),
        "remove_worker": lambda: s.remove_worker("w"),
    }


def assert_unavailable(calls: dict, kind: str, path) -> None:
    for name, call in calls.items():
        with pytest.raises(StorageUnavailable) as info:
            call()
        assert info.value.kind == kind and info.value.path == str(path), name
        assert str(path) in str(info.value) and isinstance(info.value.__cause__, sqlite3.Error)


def test_a_full_disk_is_storage_unavailable_costs_nothing_and_resumes(small_disk):
    path = small_disk / "rg.db"
    s = SQLiteStorage(path)
    created = s.create_sweep({}, 1, 0, [spec(0), spec(1)])
    job = s.claim("w", 30.0)
    s.heartbeat("w", job.id)
    sizes = table_sizes(path)
    filler = fill(small_disk)
    calls = write_calls(s, job.id, created.job_ids[1], created.sweep.id)
    assert_unavailable(calls, "full", path)
    with pytest.raises(StorageUnavailable, match="the disk is full"):
        s.heartbeat("w", job.id)
    # nothing changed, reads go on, and the job keeps its lease and its attempts
    assert table_sizes(path) == sizes
    held = s.get_job(job.id)
    assert (held.state, held.attempts, held.lease_owner) == ("running", 0, "w")
    assert s.get_sweep(created.sweep.id).counts["queued"] == 1 and s.changed() in (True, False)
    filler.unlink()  # space returns: the same calls on the same connection succeed
    assert calls["heartbeat"]() is None and calls["renew"]() == "ok"
    assert calls["complete"]() is True
    done = s.get_job(job.id)
    assert (done.state, done.attempts) == ("done", 0) and len(s.get_curve(job.id)["tau"]) == 50
    assert calls["create_sweep"]().new == 1
    s.close()


def test_a_read_only_database_reads_and_refuses_every_write(tmp_path):
    path = tmp_path / "rg.db"
    s = SQLiteStorage(path)
    created = s.create_sweep({}, 1, 0, [spec(0), spec(1)])
    job = s.claim("w", 30.0)
    s.close()
    sizes = table_sizes(path)
    ro = SQLiteStorage(path, read_only=True)
    assert ro.schema_version == 4 and ro.get_job(job.id).lease_owner == "w"
    assert_unavailable(write_calls(ro, job.id, created.job_ids[1], created.sweep.id),
                       "read-only", path)
    assert table_sizes(path) == sizes
    ro.close()
    with pytest.raises(StorageUnavailable, match="cannot be opened") as info:
        SQLiteStorage(tmp_path / "missing.db", read_only=True)
    assert info.value.kind == "cannot-open"


def test_a_read_only_file_system_is_storage_unavailable_at_open(small_disk):
    SQLiteStorage(small_disk / "rg.db").close()
    subprocess.run(["mount", "-o", "remount,ro", str(small_disk)], check=True, timeout=30)
    with pytest.raises(StorageUnavailable, match="cannot be opened") as info:
        SQLiteStorage(small_disk / "rg.db")
    assert info.value.kind == "cannot-open"
    with pytest.raises(StorageUnavailable, match="folder cannot be created.*Read-only"):
        SQLiteStorage(small_disk / "new" / "rg.db")


def test_a_lock_held_beyond_the_busy_timeout_is_storage_unavailable(tmp_path):
    path = tmp_path / "rg.db"
    s = SQLiteStorage(path, busy_timeout_s=0.1)
    other = sqlite3.connect(path, isolation_level=None)
    other.execute("BEGIN IMMEDIATE")  # another process's write transaction
    with pytest.raises(StorageUnavailable, match="busy timeout") as info:
        s.heartbeat("w")
    assert info.value.kind == "busy"
    other.execute("ROLLBACK")
    other.close()
    s.heartbeat("w")
    assert [w.id for w in s.workers_alive(10.0)] == ["w"]
    s.close()


# ------------------------------------------------------------------------- a sweep posted again
def post(s: SQLiteStorage, **body) -> st.SweepCreated:
    """What POST /sweeps does with a body."""
    req = SweepRequest(**body)
    return s.create_sweep(req.model_dump(mode="json"), req.seed, req.priority,
                          req.expand(Settings(), "0.1.0"), force=req.force)


def test_posting_a_sweep_again_returns_it(db):
    a = post(db, **BODY)
    assert not a.existing and (a.new, a.reused) == (8, 0)
    b = post(db, **BODY)
    assert b.existing and b.sweep.id == a.sweep.id and b.job_ids == a.job_ids
    assert (b.new, b.reused) == (0, 8) and b.sweep.identity == a.sweep.identity
    assert db.list_sweeps()[1] == 1 and db.get_job(a.job_ids[0]).sweep_ids == [a.sweep.id]
    assert post(db, **dict(BODY, histogram_taus=[])).existing  # the default, written out
    # another label or seed is another sweep (the jobs of the same identity are reused)
    other = post(db, **dict(BODY, label="other"))
    assert not other.existing and other.sweep.id != a.sweep.id and other.reused == 8
    assert not post(db, **dict(BODY, seed=6)).existing
    # force makes new jobs and a new sweep; posting again then returns the newest
    forced = post(db, **dict(BODY, force=True))
    assert not forced.existing and forced.new == 8 and not set(forced.job_ids) & set(a.job_ids)
    assert forced.sweep.identity == a.sweep.identity
    again = post(db, **BODY)
    assert again.existing and again.sweep.id == forced.sweep.id
    assert db.list_sweeps()[1] == 4


def test_a_repost_with_another_priority_reprioritises_the_sweep(db):
    a = post(db, **BODY)
    shared = post(db, **dict(TINY, label="shared", eps=[0.9], mu=[0.1], seed=5, replicas=2,
                             priority=7))
    assert shared.reused == 2 and shared.job_ids == a.job_ids[:2]
    up = post(db, **dict(BODY, priority=5))
    assert up.existing and up.sweep.id == a.sweep.id and up.sweep.priority == 5
    assert up.sweep.spec["priority"] == 5  # the spec as last posted
    assert [db.get_job(j).priority for j in a.job_ids] == [7, 7] + [5] * 6
    down = post(db, **dict(BODY, priority=-3))
    assert down.existing and down.sweep.priority == -3
    assert [db.get_job(j).priority for j in a.job_ids] == [7, 7] + [-3] * 6  # shared: 7
    low = db.create_sweep({"label": "low"}, 1, -1, [JobSpec(dict(P), 1, "0.1.0", -1)]).job_ids[0]
    order = [db.claim("w", 30.0).id for _ in range(4)]
    assert order == a.job_ids[:2] + [low, a.job_ids[2]]


def test_a_sweep_that_failed_or_was_cancelled_is_posted_anew(db):
    a = post(db, **BODY)
    failed = db.claim("w", 30.0)
    db.fail(failed.id, "w", "boom")
    b = post(db, **BODY)  # the failed job is not reused: a new sweep reruns it
    assert not b.existing and (b.new, b.reused) == (1, 7)
    assert b.job_ids[1:] == a.job_ids[1:] and b.job_ids[0] not in a.job_ids
    assert post(db, **BODY).sweep.id == b.sweep.id  # that one is returned from now on
    first = db.cancel_sweep(a.sweep.id)  # all its unfinished jobs are b's too: they go on
    assert (first.changed, first.jobs_cancelled, first.state) == (True, 0, "cancelled")
    second = db.cancel_sweep(b.sweep.id)
    assert (second.changed, second.jobs_cancelled) == (True, 8)
    c = post(db, **BODY)
    assert not c.existing and c.new == 8 and c.sweep.state == "queued"


def test_a_grid_that_repeats_a_job_holds_it_twice_and_is_found_again(db):
    first = db.create_sweep({"label": "twice"}, 1, 0, [spec(0), spec(1), spec(0)])
    assert (first.new, first.reused) == (2, 1) and first.job_ids[0] == first.job_ids[2]
    again = db.create_sweep({"label": "twice"}, 1, 0, [spec(0), spec(1), spec(0)])
    assert again.existing and again.job_ids == first.job_ids
    # listed, each of the two records of the repeated job has its sweeps (another one too)
    other = db.create_sweep({"label": "other"}, 1, 0, [spec(0)])
    assert other.job_ids == first.job_ids[:1]
    jobs, total = db.list_sweep_jobs(first.sweep.id)
    assert total == 3 and [j.id for j in jobs] == first.job_ids
    assert [j.sweep_ids for j in jobs] == [[first.sweep.id, other.sweep.id], [first.sweep.id],
                                           [first.sweep.id, other.sweep.id]]
    assert db.get_job(first.job_ids[0]).sweep_ids == jobs[0].sweep_ids
    forced = db.create_sweep({"label": "twice"}, 1, 0, [spec(0), spec(1), spec(0)], force=True)
    assert forced.new == 3 and len(set(forced.job_ids)) == 3


# ------------------------------------------------------------------------- cancelling a sweep
def test_cancelling_a_finished_sweep_changes_nothing_and_says_so(db):
    done = db.create_sweep({"label": "done"}, 1, 0, [spec(0), spec(1)])
    failed = db.create_sweep({"label": "failed"}, 1, 0, [spec(2)])
    for _ in range(2):
        job = db.claim("w", 30.0)
        assert db.complete(job.id, "w", JobResult(curves={"tau": np.zeros(2)}))
    db.fail(db.claim("w", 30.0).id, "w", "boom")
    for created, state in ((done, "done"), (failed, "failed")):
        before = table_sizes(db.path), raw_rows(db.path, "SELECT * FROM sweeps"), \
            raw_rows(db.path, "SELECT * FROM jobs")
        out = db.cancel_sweep(created.sweep.id)
        assert isinstance(out, st.SweepRecord) and out.id == created.sweep.id
        assert (out.changed, out.jobs_cancelled, out.state, out.cancelled) == (False, 0, state,
                                                                               False)
        assert (table_sizes(db.path), raw_rows(db.path, "SELECT * FROM sweeps"),
                raw_rows(db.path, "SELECT * FROM jobs")) == before


def test_cancelling_a_sweep_counts_the_jobs_it_cancelled(db):
    a = db.create_sweep({"label": "a"}, 1, 0, [spec(0), spec(1), spec(2), spec(3)])
    b = db.create_sweep({"label": "b"}, 1, 0, [spec(3)])  # shares a's last job
    job = db.claim("w", 30.0)
    db.complete(job.id, "w", JobResult(curves={"tau": np.zeros(2)}))  # a's first job done
    db.claim("w", 30.0)  # its second runs
    out = db.cancel_sweep(a.sweep.id)
    assert out.changed and out.jobs_cancelled == 2 and out.state == "cancelled"
    assert [db.get_job(j).state for j in a.job_ids] == ["done", "cancelled", "cancelled",
                                                        "queued"]
    again = db.cancel_sweep(a.sweep.id)  # already cancelled: nothing more
    assert (again.changed, again.jobs_cancelled, again.state) == (False, 0, "cancelled")
    last = db.cancel_sweep(b.sweep.id)
    assert (last.changed, last.jobs_cancelled) == (True, 1)
    assert db.cancel_sweep(999) is None


# ------------------------------------------------------------------------- health
def test_health_says_degraded_when_jobs_wait_and_no_worker_lives(db):
    h = db.health(10.0)
    assert (h.status, h.workers) == ("ok", []) and h.jobs == dict.fromkeys(JOB_STATES, 0)
    ids = db.create_sweep({}, 1, 0, [spec(0), spec(1)]).job_ids
    h = db.health(10.0)
    assert h.status == "degraded" and h.jobs["queued"] == 2 and h.jobs == db.queue_depth()
    db.heartbeat("w1")
    h = db.health(10.0)
    assert h.status == "ok" and [w.id for w in h.workers] == ["w1"]
    assert db.health(-1.0).status == "degraded"  # w1 not seen within the window
    job = db.claim("w1", 30.0)
    db.remove_worker("w1")
    db.cancel_job(ids[1])
    h = db.health(10.0)
    assert h.status == "degraded" and h.jobs["running"] == 1  # its worker is gone
    db.heartbeat("w2")
    assert db.complete(job.id, "w1", JobResult(curves={"tau": np.zeros(2)}))
    db.remove_worker("w2")
    h = db.health(10.0)
    assert h.status == "ok" and h.jobs["done"] == h.jobs["cancelled"] == 1  # nothing waits
