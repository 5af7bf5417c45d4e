"""storage/schema.py: the migrations, from every earlier schema to the current one (a database
written before the split into JobQueue and Catalog keeps its jobs and results, the legacy version
table moves to PRAGMA user_version, version 3's sweep identities, version 4's reference keys), a
newer schema refused, and opening a store while another process migrates it: the write lock is
waited for up to the migration timeout, then the busy timeout applies again."""
from __future__ import annotations

import json
import shutil
import sqlite3
import threading
import time
from pathlib import Path

import pytest

from roughgas_service import boltzmann
from roughgas_service.jobs import JobFilters, JobSpec, ParamFilter, job_identity, sweep_identity
from roughgas_service.models import SweepRequest
from roughgas_service.settings import Settings
from roughgas_service.storage import SQLiteStorage, StorageUnavailable
from roughgas_service.storage import schema

from support.storage import BODY, P, raw_rows


def version_3_store(path: Path, params: list[dict]) -> Path:
    """A database at schema version 3, in WAL mode as SQLiteStorage leaves one, holding a done
    job of each of ``params`` (ids 1, 2, ...)."""
    conn = sqlite3.connect(path, isolation_level=None)
    conn.execute("PRAGMA journal_mode = WAL")
    assert schema.migrate(conn, target=3) == 3
    for k, p in enumerate(params):
        conn.execute("INSERT INTO jobs (identity, param_hash, params, seed, kernel_version, "
                     "state, created_at, updated_at) VALUES (?, 'h', ?, 1, '0.1.0', 'done', 0, 0)",
                     (f"id{k}", json.dumps(p)))
    conn.close()
    return path


def test_migrates_a_version_1_database(tmp_path):
    path = tmp_path / "old.db"
    conn = sqlite3.connect(path, isolation_level=None)
    assert schema.migrate(conn, target=1) == 1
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
    assert s.schema_version == 4
    job = s.get_job(1)
    assert job.priority == 7 and job.state == "queued" and job.sweep_ids == [1]  # backfilled
    assert s.get_snapshots(1) == [] and s.workers_alive(10) == []
    assert s.claim("w", 5.0).id == 1
    assert s._conn().execute("PRAGMA user_version").fetchone()[0] == 4  # every step recorded
    s.close()
    assert SQLiteStorage(path).schema_version == 4  # idempotent


def test_newer_schema_is_refused(tmp_path):
    s = SQLiteStorage(tmp_path / "x.db")
    s._conn().execute("PRAGMA user_version = 99")
    s.close()
    with pytest.raises(RuntimeError, match="newer"):
        SQLiteStorage(tmp_path / "x.db")


# ------------------------------------------------------------------------- a database from before
PRE_SPLIT = Path(__file__).parent / "data" / "roughgas-pre-split.db"  # tests/service/data/README.md


def test_a_database_written_before_the_split_keeps_its_jobs(tmp_path):
    path = tmp_path / "old.db"
    shutil.copy(PRE_SPLIT, path)
    assert raw_rows(path, "SELECT MAX(version) FROM schema_version") == [(2,)]
    old_jobs = {r[0]: r[1:] for r in raw_rows(
        path, "SELECT id, identity, state, params, seed, kernel_version FROM jobs")}
    old_curves = {(r[0], r[1]): r[2] for r in raw_rows(path, "SELECT job_id, name, data FROM curves")}
    old_sweep_jobs = {sid: [j for _, j in sorted((p, j) for s, p, j in raw_rows(
        path, "SELECT sweep_id, position, job_id FROM sweep_jobs") if s == sid)] for sid in (1, 2)}

    s = SQLiteStorage(path)  # migrates: the version moves to PRAGMA user_version
    assert s.schema_version == 4
    assert raw_rows(path, "PRAGMA user_version") == [(4,)]
    assert raw_rows(path, "SELECT name FROM sqlite_master WHERE name = 'schema_version'") == []
    for jid, (identity, state, params, seed, kversion) in old_jobs.items():
        job = s.get_job(jid)
        assert (job.identity, job.state) == (identity, state)
        assert job_identity(json.loads(params), seed, kversion) == identity  # the rule is unchanged
    assert raw_rows(path, "SELECT id, reference_key FROM jobs ORDER BY id") == [
        (jid, boltzmann.reference_key(json.loads(params)))
        for jid, (_, _, params, _, _) in sorted(old_jobs.items())]  # v4 backfilled them

    # the results as stored
    for jid in (1, 2, 3):
        curve = s.get_curve(jid)
        assert {name for j, name in old_curves if j == jid} == set(curve)
        for name, a in curve.items():
            assert a.tobytes() == old_curves[jid, name]
        assert [(h.tau, h.quantity) for h in s.get_histograms(jid)] == [(1.0, "ln_w"), (1.0, "v")]
        assert all(h.counts.sum() + h.excluded == 32 for h in s.get_histograms(jid))
        (snap,) = s.get_snapshots(jid)
        assert snap.tau == 2.0 and snap.v.shape == snap.w.shape == (32, 3)
        assert s.get_job(jid).summary["final"]["T"] == curve["T"][-1]
    assert [s.get_sweep(i).state for i in (1, 2)] == ["failed", "running"]

    # the same two sweeps posted again: every queued or done job is reused with its id; the
    # failed job (4) and the cancelled one (7) are not, and get new jobs of the same identity
    kversion = old_jobs[1][4]
    again = {}
    for sweep_id in (1, 2):
        req = SweepRequest(**s.get_sweep(sweep_id).spec)
        again[sweep_id] = s.create_sweep(req.model_dump(mode="json"), req.seed, req.priority,
                                         req.expand(Settings(), kversion), force=req.force)
        identities = [s.get_job(j).identity for j in again[sweep_id].job_ids]
        assert identities == [old_jobs[j][0] for j in old_sweep_jobs[sweep_id]]
    a, b = again[1], again[2]
    assert a.job_ids[:3] == [1, 2, 3] and a.job_ids[3] > 7 and (a.new, a.reused) == (1, 3)
    assert b.job_ids[:3] == [a.job_ids[3], 5, 6] and b.job_ids[3] > a.job_ids[3]
    assert (b.new, b.reused) == (1, 3)

    # schema 3: the migration gave each old sweep the identity its request has when posted now;
    # they held a failed or cancelled job, so the posts above made new sweeps, returned from now on
    old_identities = dict(raw_rows(path, "SELECT id, identity FROM sweeps WHERE id <= 2"))
    assert old_identities == {1: a.sweep.identity, 2: b.sweep.identity}
    assert not a.existing and not b.existing and (a.sweep.id, b.sweep.id) == (3, 4)
    for sweep_id, created in ((1, a), (2, b)):
        req = SweepRequest(**s.get_sweep(sweep_id).spec)
        third = s.create_sweep(req.model_dump(mode="json"), req.seed, req.priority,
                               req.expand(Settings(), kversion), force=req.force)
        assert third.existing and (third.sweep.id, third.job_ids) == (created.sweep.id,
                                                                      created.job_ids)
    # the old jobs lack a parameter added since ("shape", made up): found by its default
    shape = JobFilters(params=(ParamFilter("shape", ("sphere",), default="sphere"),))
    assert s.find_jobs(shape)[1] == 9 and s.find_jobs(JobFilters(sweep_id=1))[1] == 4
    s.close()


def test_a_database_before_schema_3_opened_read_only_is_read_as_it_is(tmp_path):
    path = tmp_path / "old.db"
    shutil.copy(PRE_SPLIT, path)
    before = path.read_bytes()
    s = SQLiteStorage(path, read_only=True)
    sweeps, total = s.list_sweeps()
    assert total == 2 and [x.identity for x in sweeps] == [sweep_identity(x.spec, x.seed)
                                                             for x in sweeps]
    inf = s.find_jobs(JobFilters(params=(ParamFilter("mu", minimum="inf"),)))[0]
    assert [j.id for j in inf] == [2, 4, 5, 6, 7]  # A's jobs at mu = inf (2, 4) and B's (4-7)
    # no reference_key column below schema 4: the records compute it as migration 4 would
    jobs = s.list_sweep_jobs(1)[0] + inf
    assert [j.reference_key for j in jobs] == [boltzmann.reference_key(j.params) for j in jobs]
    assert s.health(3600.0).jobs == s.queue_depth() and s.get_sweep(1).state == "failed"
    s.close()
    assert path.read_bytes() == before


def test_a_legacy_version_table_at_version_1_is_migrated(tmp_path):
    path = tmp_path / "v1.db"
    conn = sqlite3.connect(path, isolation_level=None)
    schema.migrate(conn, target=1)
    conn.execute("PRAGMA user_version = 0")  # as the code before user_version left it
    conn.execute("CREATE TABLE schema_version (version INTEGER NOT NULL, applied_at REAL NOT NULL)")
    conn.execute("INSERT INTO schema_version VALUES (1, 0)")
    conn.close()
    s = SQLiteStorage(path)
    assert s.schema_version == 4 and raw_rows(path, "PRAGMA user_version") == [(4,)]
    assert "priority" in [r[1] for r in raw_rows(path, "PRAGMA table_info(jobs)")]  # step 2 ran
    assert raw_rows(path, "SELECT name FROM sqlite_master WHERE name = 'schema_version'") == []
    s.close()


# ------------------------------------------------------------------------- schema version 3
def test_migrating_to_version_3_computes_the_identity_of_every_stored_sweep(tmp_path):
    path = tmp_path / "v2.db"
    conn = sqlite3.connect(path, isolation_level=None)
    assert schema.migrate(conn, target=2) == 2
    specs = [(SweepRequest(**dict(BODY, seed=s)).model_dump(mode="json"), s) for s in (5, 6)]
    for body, seed in specs:
        conn.execute("INSERT INTO sweeps (created_at, spec, seed, priority, cancelled, n_jobs) "
                     "VALUES (0, ?, ?, 0, 0, 8)", (json.dumps(body), seed))
    conn.close()
    s = SQLiteStorage(path)
    assert s.schema_version == 4
    assert raw_rows(path, "SELECT identity FROM sweeps ORDER BY id") == [
        (sweep_identity(body, seed),) for body, seed in specs]
    assert ("sweeps_identity",) in raw_rows(path, "SELECT name FROM sqlite_master WHERE "
                                                  "type = 'index'")
    plan = " ".join(r[3] for r in raw_rows(path, "EXPLAIN QUERY PLAN SELECT id FROM sweeps "
                                                 "WHERE identity = 'x'"))
    assert "INDEX sweeps_identity" in plan
    s.close()


def test_version_4_keeps_each_jobs_reference_key_in_an_index(tmp_path):
    """Migration 3 -> 4: the reference key of every stored job (boltzmann.reference_key, here of
    an EDMD job stored before ``method`` existed and of a DSMC job of the same collision rule
    with another N, and of another rule) computed into its column; a job stored afterwards gets
    it too; the reference search reads the index (reference_key, state), not every job."""
    rows = [P, dict(P, method="dsmc", n_particles=10**5), dict(P, eps=0.8, method="dsmc")]
    path = version_3_store(tmp_path / "v3.db", rows)
    s = SQLiteStorage(path)
    keys = raw_rows(path, "SELECT reference_key FROM jobs ORDER BY id")
    assert keys == [(boltzmann.reference_key(p),) for p in rows]
    assert keys[0] == keys[1] != keys[2]
    new = s.create_sweep({}, 1, 0, [JobSpec(dict(P, method="dsmc", n_particles=7), 1, "0.1.0")])
    assert raw_rows(path, f"SELECT reference_key FROM jobs WHERE id = {new.job_ids[0]}") == keys[:1]
    # the records carry the keys the migration computed, and the search takes them from there
    assert [s.get_job(i).reference_key for i in (1, 2, 3)] == [k for (k,) in keys]
    found, _ = s.find_jobs(boltzmann.reference_filters(s.get_job(1).reference_key))
    assert [j.id for j in found] == [2]  # done, DSMC, the same rule; not the queued new one
    plan = " ".join(r[3] for r in raw_rows(path, "EXPLAIN QUERY PLAN SELECT id FROM jobs "
                                                 "WHERE reference_key = 'x' AND state = 'done'"))
    assert "INDEX jobs_reference" in plan
    s.close()


# ------------------------------------------------------------------------- a migration elsewhere
def test_opening_waits_for_another_process_migrating_up_to_the_migration_timeout(tmp_path):
    """Another process migrating a version 3 store (a connection holding the write lock while it
    runs step 4, as SQLiteStorage's opening does; with 150 000 jobs and more that step outlasts
    the default busy timeout of 10 s).  A store opened meanwhile with a busy timeout of 50 ms
    fails as "busy", naming the migration timeout, when that is 50 ms too; with a migration
    timeout of 60 s it waits until the lock is released (after 0.5 s, ten busy timeouts), finds
    version 4 and opens, with its busy timeout of 50 ms again.  A store whose schema is current
    is opened without the write lock, while another process holds it."""
    rows = [P, dict(P, eps=0.8, method="dsmc")]
    path = version_3_store(tmp_path / "v3.db", rows)
    migrating = sqlite3.connect(path, isolation_level=None, check_same_thread=False)
    migrating.execute("BEGIN IMMEDIATE")
    schema.MIGRATIONS[3](migrating)
    migrating.execute("PRAGMA user_version = 4")
    with pytest.raises(StorageUnavailable, match=r"beyond the migration timeout \(0.05 s") as info:
        SQLiteStorage(path, busy_timeout_s=0.05, migration_timeout_s=0.05)
    assert info.value.kind == "busy" and raw_rows(path, "PRAGMA user_version") == [(3,)]
    release = threading.Timer(0.5, migrating.execute, ("COMMIT",))
    release.start()
    try:
        s = SQLiteStorage(path, busy_timeout_s=0.05, migration_timeout_s=60.0)
    finally:
        release.join()
    assert s.schema_version == 4 and s._conn().execute("PRAGMA busy_timeout").fetchone()[0] == 50
    assert [s.get_job(i).reference_key for i in (1, 2)] == [boltzmann.reference_key(p)
                                                           for p in rows]
    migrating.execute("BEGIN IMMEDIATE")  # a long write of another process
    with pytest.raises(StorageUnavailable, match="beyond the busy timeout") as info:
        s.heartbeat("w")
    assert info.value.kind == "busy"
    current = SQLiteStorage(path, busy_timeout_s=0.05, migration_timeout_s=0.05)
    assert current.schema_version == 4 and current.get_job(2).state == "done"
    migrating.execute("ROLLBACK")
    for each in (s, current, migrating):
        each.close()
