"""Storage of sweeps, jobs and results, and the job queue: the only module that speaks SQL.

``Storage`` (a typing.Protocol) is the interface the worker and the routes use; ``SQLiteStorage``
is its one implementation so far.  A server database or a distributed executor can be added as a
second class with the same methods without touching worker.py or api.py.

SQLite conventions: WAL journal (readers never block the writer), ``synchronous=NORMAL``, a busy
timeout (default 10 s) on every connection, one connection per thread and process, every write in
a short ``BEGIN IMMEDIATE`` transaction (the write lock is taken up front, so a transaction never
has to upgrade a read lock, which is what produces "database is locked" under load), every value
bound as a parameter.  Arrays are stored as little-endian float64 BLOBs.

Job identity (the canonical parameters and their hash, jobs.py).  A sweep reuses the newest job
with the same identity that is queued, running or done; failed and cancelled jobs are not reused
and ``force`` always creates a new job.

Lifecycle (DESIGN.md).  ``claim`` takes the highest-priority oldest queued job atomically and
gives it a lease (``changed`` tells an idle worker cheaply when to try again); the worker
``renew``s it between chunks (which also tells it of a cancellation); ``complete`` stores all
results and the summary in one transaction; ``fail`` either requeues (retryable errors) or fails
the job; ``release`` hands a job back unchanged on a graceful stop.  ``requeue_expired`` (also
run at every claim) puts a running job whose lease has expired back in the queue with
attempts + 1, or fails it once attempts reaches ``max_attempts`` (3) with the last error.  Only
the lease owner's renew/complete/fail counts.
"""
from __future__ import annotations

import json
import math
import os
import socket
import sqlite3
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Iterable, Iterator, Literal, Protocol, Sequence, runtime_checkable

import numpy as np

from .jobs import (JobSpec, canonical_json, canonical_params, canonical_value, job_identity,
                   param_hash)

JOB_STATES = ("queued", "running", "done", "failed", "cancelled")
SWEEP_STATES = JOB_STATES
TERMINAL = ("done", "failed", "cancelled")
MAX_ATTEMPTS = 3
LeaseStatus = Literal["ok", "cancelled", "lost"]


# ------------------------------------------------------------------------- records
@dataclass
class JobRecord:
    id: int
    identity: str
    param_hash: str
    params: dict[str, Any]
    seed: int
    kernel_version: str
    state: str
    attempts: int
    priority: int
    lease_owner: str | None
    lease_expires: float | None
    progress_tau: float
    progress_collisions: int
    error: str | None
    summary: dict[str, Any] | None
    created_at: float
    started_at: float | None
    finished_at: float | None
    updated_at: float
    sweep_ids: list[int] = field(default_factory=list)


@dataclass
class SweepRecord:
    id: int
    created_at: float
    spec: dict[str, Any]
    seed: int
    priority: int
    cancelled: bool
    n_jobs: int
    counts: dict[str, int]
    state: str
    progress: float


@dataclass
class SweepCreated:
    sweep: SweepRecord
    new: int
    reused: int
    job_ids: list[int]


@dataclass
class Histogram:
    tau: float
    quantity: str                 # "ln_w" (ln |w|) or "v" (|v|)
    edges: np.ndarray             # bins + 1 edges
    counts: np.ndarray            # bins counts (float64)
    excluded: int = 0             # values left out (|w| = 0 has no logarithm)


@dataclass
class Snapshot:
    tau: float
    v: np.ndarray                 # (N, 3)
    w: np.ndarray                 # (N, 3)


@dataclass
class JobResult:
    curves: dict[str, np.ndarray]                   # name -> 1-d float64 (tau, T, R, ...)
    histograms: list[Histogram] = field(default_factory=list)
    snapshots: list[Snapshot] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)


@dataclass
class WorkerRecord:
    id: str
    pid: int
    host: str
    started_at: float
    last_seen: float
    job_id: int | None


# ------------------------------------------------------------------------- interface
@runtime_checkable
class Storage(Protocol):
    """The queue and result store the worker and the routes depend on."""

    # sweeps and jobs
    def create_sweep(self, spec: dict[str, Any], seed: int, priority: int,
                     jobs: Sequence[JobSpec], force: bool = False) -> SweepCreated: ...
    def get_sweep(self, sweep_id: int) -> SweepRecord | None: ...
    def list_sweeps(self, state: str | None = None, limit: int = 50,
                    offset: int = 0) -> tuple[list[SweepRecord], int]: ...
    def cancel_sweep(self, sweep_id: int) -> SweepRecord | None: ...
    def list_sweep_jobs(self, sweep_id: int, state: str | None = None, limit: int = 50,
                        offset: int = 0) -> tuple[list[JobRecord], int]: ...
    def get_job(self, job_id: int) -> JobRecord | None: ...
    def cancel_job(self, job_id: int) -> JobRecord | None: ...
    # the queue
    def claim(self, worker_id: str, lease_s: float,
              kernel_version: str | None = None) -> JobRecord | None: ...
    def renew(self, job_id: int, worker_id: str, lease_s: float, progress_tau: float,
              progress_collisions: int) -> LeaseStatus: ...
    def complete(self, job_id: int, worker_id: str, result: JobResult) -> bool: ...
    def fail(self, job_id: int, worker_id: str, error: str, retry: bool = False) -> str | None: ...
    def release(self, job_id: int, worker_id: str) -> bool: ...
    def requeue_expired(self, now: float | None = None) -> int: ...
    def changed(self) -> bool: ...
    # results
    def get_curve(self, job_id: int) -> dict[str, np.ndarray] | None: ...
    def get_histograms(self, job_id: int) -> list[Histogram]: ...
    def get_snapshots(self, job_id: int) -> list[Snapshot]: ...
    # workers and health
    def heartbeat(self, worker_id: str, job_id: int | None = None) -> None: ...
    def remove_worker(self, worker_id: str) -> None: ...
    def workers_alive(self, within_s: float) -> list[WorkerRecord]: ...
    def queue_depth(self) -> dict[str, int]: ...
    def close(self) -> None: ...


# ------------------------------------------------------------------------- schema
SCHEMA_V1 = """
CREATE TABLE sweeps (
    id          INTEGER PRIMARY KEY,
    created_at  REAL NOT NULL,
    spec        TEXT NOT NULL,
    seed        INTEGER NOT NULL,
    priority    INTEGER NOT NULL DEFAULT 0,
    cancelled   INTEGER NOT NULL DEFAULT 0,
    n_jobs      INTEGER NOT NULL
);
CREATE TABLE jobs (
    id                  INTEGER PRIMARY KEY,
    identity            TEXT NOT NULL,
    param_hash          TEXT NOT NULL,
    params              TEXT NOT NULL,
    seed                INTEGER NOT NULL,
    kernel_version      TEXT NOT NULL,
    state               TEXT NOT NULL
        CHECK (state IN ('queued', 'running', 'done', 'failed', 'cancelled')),
    attempts            INTEGER NOT NULL DEFAULT 0,
    lease_owner         TEXT,
    lease_expires       REAL,
    progress_tau        REAL NOT NULL DEFAULT 0,
    progress_collisions INTEGER NOT NULL DEFAULT 0,
    error               TEXT,
    summary             TEXT,
    created_at          REAL NOT NULL,
    started_at          REAL,
    finished_at         REAL,
    updated_at          REAL NOT NULL
);
CREATE INDEX jobs_identity ON jobs (identity);
CREATE INDEX jobs_state ON jobs (state);
CREATE TABLE sweep_jobs (
    sweep_id  INTEGER NOT NULL REFERENCES sweeps (id),
    position  INTEGER NOT NULL,
    job_id    INTEGER NOT NULL REFERENCES jobs (id),
    reused    INTEGER NOT NULL,
    PRIMARY KEY (sweep_id, position)
);
CREATE INDEX sweep_jobs_job ON sweep_jobs (job_id);
CREATE TABLE curves (
    job_id  INTEGER NOT NULL REFERENCES jobs (id),
    name    TEXT NOT NULL,
    data    BLOB NOT NULL,
    PRIMARY KEY (job_id, name)
);
CREATE TABLE histograms (
    job_id    INTEGER NOT NULL REFERENCES jobs (id),
    idx       INTEGER NOT NULL,
    tau       REAL NOT NULL,
    quantity  TEXT NOT NULL,
    edges     BLOB NOT NULL,
    counts    BLOB NOT NULL,
    excluded  INTEGER NOT NULL DEFAULT 0,
    PRIMARY KEY (job_id, idx, quantity)
);
"""

# v2: job priorities (backfilled from their sweeps) with a queue index, per-particle snapshots,
# and the workers table behind /health.
SCHEMA_V2 = """
ALTER TABLE jobs ADD COLUMN priority INTEGER NOT NULL DEFAULT 0;
UPDATE jobs SET priority = COALESCE((SELECT MAX(s.priority) FROM sweep_jobs sj
    JOIN sweeps s ON s.id = sj.sweep_id WHERE sj.job_id = jobs.id), 0);
DROP INDEX jobs_state;
CREATE INDEX jobs_queue ON jobs (state, priority DESC, id);
CREATE TABLE snapshots (
    job_id  INTEGER NOT NULL REFERENCES jobs (id),
    idx     INTEGER NOT NULL,
    tau     REAL NOT NULL,
    n       INTEGER NOT NULL,
    v       BLOB NOT NULL,
    w       BLOB NOT NULL,
    PRIMARY KEY (job_id, idx)
);
CREATE TABLE workers (
    id          TEXT PRIMARY KEY,
    pid         INTEGER NOT NULL,
    host        TEXT NOT NULL,
    started_at  REAL NOT NULL,
    last_seen   REAL NOT NULL,
    job_id      INTEGER
);
"""

#: MIGRATIONS[i] takes the schema from version i to version i + 1
MIGRATIONS: list[str] = [SCHEMA_V1, SCHEMA_V2]
SCHEMA_VERSION = len(MIGRATIONS)


def _statements(script: str) -> Iterable[str]:
    return (s.strip() for s in script.split(";") if s.strip())


def schema_version(conn: sqlite3.Connection) -> int:
    row = conn.execute("SELECT name FROM sqlite_master WHERE type = 'table' AND "
                       "name = 'schema_version'").fetchone()
    if row is None:
        return 0
    row = conn.execute("SELECT MAX(version) FROM schema_version").fetchone()
    return int(row[0] or 0)


def migrate(conn: sqlite3.Connection, target: int = SCHEMA_VERSION) -> int:
    """Bring the database to schema version ``target``, one step a transaction.  Safe when
    several processes open a new database at once (each step re-reads the version under the
    write lock).  Returns the version reached."""
    if target > SCHEMA_VERSION:
        raise ValueError(f"schema version {target} is newer than this code ({SCHEMA_VERSION})")
    while True:
        conn.execute("BEGIN IMMEDIATE")
        try:
            conn.execute("CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL, "
                         "applied_at REAL NOT NULL)")
            current = schema_version(conn)
            if current > SCHEMA_VERSION:
                raise RuntimeError(f"database schema version {current} is newer than this "
                                   f"code ({SCHEMA_VERSION}); upgrade roughgas_service")
            if current >= target:
                conn.execute("COMMIT")
                return current
            for stmt in _statements(MIGRATIONS[current]):
                conn.execute(stmt)
            conn.execute("INSERT INTO schema_version (version, applied_at) VALUES (?, ?)",
                         (current + 1, time.time()))
            conn.execute("COMMIT")
        except BaseException:
            conn.execute("ROLLBACK")
            raise


# ------------------------------------------------------------------------- helpers
def _blob(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a, dtype="<f8").tobytes()


def _array(b: bytes, shape: tuple[int, ...] | None = None) -> np.ndarray:
    a = np.frombuffer(b, dtype="<f8").astype(np.float64)
    return a.reshape(shape) if shape else a


_JOB_COLUMNS = ("id, identity, param_hash, params, seed, kernel_version, state, attempts, "
                "priority, lease_owner, lease_expires, progress_tau, progress_collisions, error, "
                "summary, created_at, started_at, finished_at, updated_at")


def _job(row: sqlite3.Row) -> JobRecord:
    return JobRecord(
        id=row["id"], identity=row["identity"], param_hash=row["param_hash"],
        params=json.loads(row["params"]), seed=row["seed"], kernel_version=row["kernel_version"],
        state=row["state"], attempts=row["attempts"], priority=row["priority"],
        lease_owner=row["lease_owner"], lease_expires=row["lease_expires"],
        progress_tau=row["progress_tau"], progress_collisions=row["progress_collisions"],
        error=row["error"], summary=json.loads(row["summary"]) if row["summary"] else None,
        created_at=row["created_at"], started_at=row["started_at"],
        finished_at=row["finished_at"], updated_at=row["updated_at"])


#: sweeps with their job counts and state; {jobs_of} narrows the counted jobs (to one sweep's,
#: so that reading one sweep does not aggregate the jobs of every sweep in the database)
_SWEEP_SELECT_TEMPLATE = """
WITH c AS (
    SELECT sj.sweep_id AS sweep_id,
           COUNT(*) AS total,
           SUM(j.state = 'queued') AS queued,
           SUM(j.state = 'running') AS running,
           SUM(j.state = 'done') AS done,
           SUM(j.state = 'failed') AS failed,
           SUM(j.state = 'cancelled') AS cancelled_jobs
    FROM sweep_jobs sj JOIN jobs j ON j.id = sj.job_id
    {jobs_of}
    GROUP BY sj.sweep_id
), s AS (
    SELECT sweeps.*, c.total, c.queued, c.running, c.done, c.failed, c.cancelled_jobs,
           CASE
               WHEN c.done = c.total THEN 'done'
               WHEN sweeps.cancelled THEN 'cancelled'
               WHEN c.running > 0 OR (c.queued > 0 AND c.queued < c.total) THEN 'running'
               WHEN c.queued = c.total THEN 'queued'
               WHEN c.failed > 0 THEN 'failed'
               ELSE 'cancelled'
           END AS state
    FROM sweeps JOIN c ON c.sweep_id = sweeps.id
)
SELECT * FROM s
"""
_SWEEP_SELECT = _SWEEP_SELECT_TEMPLATE.format(jobs_of="")
_ONE_SWEEP_SELECT = _SWEEP_SELECT_TEMPLATE.format(jobs_of="WHERE sj.sweep_id = :sweep_id")


class SQLiteStorage:
    """The Storage interface over one SQLite file (created with its folder if missing)."""

    def __init__(self, path: str | os.PathLike = "./data/roughgas.db", busy_timeout_s: float = 10.0,
                 max_attempts: int = MAX_ATTEMPTS, migrate_schema: bool = True):
        self.path = os.fspath(path)
        self.busy_timeout_s = float(busy_timeout_s)
        self.max_attempts = int(max_attempts)
        self._local = threading.local()
        self._all: list[sqlite3.Connection] = []
        self._lock = threading.Lock()
        if self.path != ":memory:":
            folder = os.path.dirname(os.path.abspath(self.path))
            os.makedirs(folder, exist_ok=True)
        conn = self._conn()
        conn.execute("PRAGMA journal_mode = WAL")
        if migrate_schema:
            migrate(conn)

    # -- connections and transactions ----------------------------------------------------
    def _conn(self) -> sqlite3.Connection:
        conn = getattr(self._local, "conn", None)
        if conn is not None and self._local.pid == os.getpid():
            return conn
        conn = sqlite3.connect(self.path, timeout=self.busy_timeout_s, isolation_level=None,
                               check_same_thread=False)
        conn.row_factory = sqlite3.Row
        conn.execute(f"PRAGMA busy_timeout = {int(self.busy_timeout_s * 1000)}")
        conn.execute("PRAGMA synchronous = NORMAL")
        conn.execute("PRAGMA foreign_keys = ON")
        self._local.conn, self._local.pid = conn, os.getpid()
        self._local.data_version = None  # per connection (``changed``)
        with self._lock:
            self._all.append(conn)
        return conn

    @contextmanager
    def _write(self) -> Iterator[sqlite3.Connection]:
        conn = self._conn()
        conn.execute("BEGIN IMMEDIATE")
        try:
            yield conn
        except BaseException:
            conn.execute("ROLLBACK")
            raise
        conn.execute("COMMIT")

    @contextmanager
    def _read(self) -> Iterator[sqlite3.Connection]:
        conn = self._conn()
        conn.execute("BEGIN")  # one consistent snapshot for several SELECTs
        try:
            yield conn
        finally:
            conn.execute("COMMIT")

    def close(self) -> None:
        with self._lock:
            for conn in self._all:
                try:
                    conn.close()
                except sqlite3.Error:
                    pass
            self._all.clear()
        self._local = threading.local()

    @property
    def schema_version(self) -> int:
        return schema_version(self._conn())

    # -- sweeps -------------------------------------------------------------------------
    def create_sweep(self, spec: dict[str, Any], seed: int, priority: int,
                     jobs: Sequence[JobSpec], force: bool = False) -> SweepCreated:
        now = time.time()
        prepared = []
        for j in jobs:
            params = canonical_params(j.params)
            prepared.append((j, params, canonical_json(params), param_hash(params),
                             job_identity(params, j.seed, j.kernel_version)))
        new = reused = 0
        job_ids: list[int] = []
        with self._write() as c:
            cur = c.execute("INSERT INTO sweeps (created_at, spec, seed, priority, cancelled, "
                            "n_jobs) VALUES (?, ?, ?, ?, 0, ?)",
                            (now, canonical_json(canonical_value(spec)), int(seed), int(priority),
                             len(prepared)))
            sweep_id = cur.lastrowid
            for pos, (j, params, params_json, phash, ident) in enumerate(prepared):
                row = None
                if not force:
                    row = c.execute("SELECT id, priority FROM jobs WHERE identity = ? AND state "
                                    "IN ('queued', 'running', 'done') ORDER BY id DESC LIMIT 1",
                                    (ident,)).fetchone()
                if row is not None:
                    job_id = row["id"]
                    if j.priority > row["priority"]:
                        c.execute("UPDATE jobs SET priority = ? WHERE id = ?", (j.priority, job_id))
                    reused += 1
                else:
                    job_id = c.execute(
                        "INSERT INTO jobs (identity, param_hash, params, seed, kernel_version, "
                        "state, attempts, priority, created_at, updated_at) "
                        "VALUES (?, ?, ?, ?, ?, 'queued', 0, ?, ?, ?)",
                        (ident, phash, params_json, int(j.seed), j.kernel_version,
                         int(j.priority), now, now)).lastrowid
                    new += 1
                c.execute("INSERT INTO sweep_jobs (sweep_id, position, job_id, reused) "
                          "VALUES (?, ?, ?, ?)", (sweep_id, pos, job_id, int(row is not None)))
                job_ids.append(job_id)
            sweep = self._one_sweep(c, sweep_id)
        return SweepCreated(sweep=sweep, new=new, reused=reused, job_ids=job_ids)

    def _one_sweep(self, c: sqlite3.Connection, sweep_id: int) -> SweepRecord | None:
        rows = self._sweep_records(c, c.execute(_ONE_SWEEP_SELECT + "WHERE id = :sweep_id",
                                                {"sweep_id": int(sweep_id)}).fetchall())
        return rows[0] if rows else None

    def _sweeps(self, c: sqlite3.Connection, where: str, args: tuple,
                tail: str = "") -> list[SweepRecord]:
        return self._sweep_records(c, c.execute(_SWEEP_SELECT + where + " " + tail,
                                                args).fetchall())

    def _sweep_records(self, c: sqlite3.Connection, rows: list) -> list[SweepRecord]:
        if not rows:
            return []
        # progress of running jobs: ln(1 + tau reached) / ln(1 + tau_max)
        ids = [r["id"] for r in rows]
        partial: dict[int, float] = {i: 0.0 for i in ids}
        marks = ",".join("?" * len(ids))
        for r in c.execute(
                f"SELECT sj.sweep_id, j.progress_tau, json_extract(j.params, '$.tau_max') AS "
                f"tau_max FROM sweep_jobs sj JOIN jobs j ON j.id = sj.job_id WHERE j.state = "
                f"'running' AND sj.sweep_id IN ({marks})", ids):
            tau_max = float(r["tau_max"] or 1.0)
            partial[r["sweep_id"]] += min(1.0, math.log1p(max(r["progress_tau"], 0.0))
                                          / math.log1p(tau_max))
        out = []
        for r in rows:
            counts = {"queued": r["queued"], "running": r["running"], "done": r["done"],
                      "failed": r["failed"], "cancelled": r["cancelled_jobs"]}
            finished = r["done"] + r["failed"] + r["cancelled_jobs"]
            out.append(SweepRecord(
                id=r["id"], created_at=r["created_at"], spec=json.loads(r["spec"]),
                seed=r["seed"], priority=r["priority"], cancelled=bool(r["cancelled"]),
                n_jobs=r["n_jobs"], counts=counts, state=r["state"],
                progress=(finished + partial[r["id"]]) / max(1, r["total"])))
        return out

    def get_sweep(self, sweep_id: int) -> SweepRecord | None:
        with self._read() as c:
            return self._one_sweep(c, sweep_id)

    def list_sweeps(self, state: str | None = None, limit: int = 50,
                    offset: int = 0) -> tuple[list[SweepRecord], int]:
        where, args = ("WHERE state = ?", (state,)) if state else ("", ())
        with self._read() as c:
            total = c.execute(f"SELECT COUNT(*) FROM ({_SWEEP_SELECT} {where})", args).fetchone()[0]
            items = self._sweeps(c, where, args + (int(limit), int(offset)),
                                 "ORDER BY id LIMIT ? OFFSET ?")
        return items, int(total)

    def cancel_sweep(self, sweep_id: int) -> SweepRecord | None:
        """Mark the sweep cancelled and cancel its queued and running jobs, except those that
        another sweep, not cancelled, also points to (they go on for that sweep)."""
        now = time.time()
        with self._write() as c:
            if c.execute("UPDATE sweeps SET cancelled = 1 WHERE id = ?",
                         (int(sweep_id),)).rowcount == 0:
                return None
            c.execute(
                "UPDATE jobs SET state = 'cancelled', finished_at = ?, updated_at = ?, "
                "error = COALESCE(error, 'cancelled with sweep ' || ?) "
                "WHERE state IN ('queued', 'running') "
                "AND id IN (SELECT job_id FROM sweep_jobs WHERE sweep_id = ?) "
                "AND NOT EXISTS (SELECT 1 FROM sweep_jobs o JOIN sweeps s ON s.id = o.sweep_id "
                "WHERE o.job_id = jobs.id AND o.sweep_id != ? AND s.cancelled = 0)",
                (now, now, int(sweep_id), int(sweep_id), int(sweep_id)))
            return self._one_sweep(c, sweep_id)

    def list_sweep_jobs(self, sweep_id: int, state: str | None = None, limit: int = 50,
                        offset: int = 0) -> tuple[list[JobRecord], int]:
        cond, args = "sj.sweep_id = ?", [int(sweep_id)]
        if state:
            cond += " AND j.state = ?"
            args.append(state)
        cols = ", ".join("j." + x.strip() for x in _JOB_COLUMNS.split(","))
        with self._read() as c:
            total = c.execute(f"SELECT COUNT(*) FROM sweep_jobs sj JOIN jobs j ON j.id = "
                              f"sj.job_id WHERE {cond}", args).fetchone()[0]
            rows = c.execute(f"SELECT {cols} FROM sweep_jobs sj JOIN jobs j ON j.id = sj.job_id "
                             f"WHERE {cond} ORDER BY sj.position LIMIT ? OFFSET ?",
                             args + [int(limit), int(offset)]).fetchall()
            jobs = [_job(r) for r in rows]
            if jobs:
                by_id = {j.id: j for j in jobs}
                marks = ",".join("?" * len(by_id))
                for r in c.execute(f"SELECT DISTINCT job_id, sweep_id FROM sweep_jobs WHERE "
                                   f"job_id IN ({marks}) ORDER BY sweep_id", list(by_id)):
                    by_id[r[0]].sweep_ids.append(r[1])
        return jobs, int(total)

    # -- jobs ---------------------------------------------------------------------------
    def get_job(self, job_id: int) -> JobRecord | None:
        with self._read() as c:
            return self._get_job(c, job_id)

    def _get_job(self, c: sqlite3.Connection, job_id: int) -> JobRecord | None:
        row = c.execute(f"SELECT {_JOB_COLUMNS} FROM jobs WHERE id = ?", (int(job_id),)).fetchone()
        if row is None:
            return None
        job = _job(row)
        job.sweep_ids = [r[0] for r in c.execute(
            "SELECT DISTINCT sweep_id FROM sweep_jobs WHERE job_id = ? ORDER BY sweep_id",
            (job.id,))]
        return job

    def cancel_job(self, job_id: int) -> JobRecord | None:
        """Cancel a queued or running job (a running one stops at its worker's next chunk);
        a finished job is returned unchanged."""
        now = time.time()
        with self._write() as c:
            c.execute("UPDATE jobs SET state = 'cancelled', finished_at = ?, updated_at = ? "
                      "WHERE id = ? AND state IN ('queued', 'running')", (now, now, int(job_id)))
            return self._get_job(c, job_id)

    # -- the queue ----------------------------------------------------------------------
    def _requeue_expired(self, c: sqlite3.Connection, now: float) -> int:
        return c.execute(
            "UPDATE jobs SET "
            "state = CASE WHEN attempts + 1 >= ? THEN 'failed' ELSE 'queued' END, "
            "finished_at = CASE WHEN attempts + 1 >= ? THEN ? ELSE NULL END, "
            "error = 'lease of worker ' || COALESCE(lease_owner, '?') || ' expired at tau ' || "
            "progress_tau || ' (worker died or stalled); attempt ' || (attempts + 1) || ' of ' || ?, "
            "attempts = attempts + 1, lease_owner = NULL, lease_expires = NULL, updated_at = ? "
            "WHERE state = 'running' AND lease_expires < ?",
            (self.max_attempts, self.max_attempts, now, self.max_attempts, now, now)).rowcount

    def requeue_expired(self, now: float | None = None) -> int:
        with self._write() as c:
            return self._requeue_expired(c, time.time() if now is None else now)

    def changed(self) -> bool:
        """Whether another connection committed since this thread last asked (True the first
        time): a cheap hint (``PRAGMA data_version``, about 2 us, no lock) that lets an idle
        worker look often and ``claim`` only when there may be something new.  The thread's own
        writes do not count; a True may be spurious (any commit, e.g. another worker's renew)."""
        version = self._conn().execute("PRAGMA data_version").fetchone()[0]
        last, self._local.data_version = getattr(self._local, "data_version", None), version
        return version != last

    def claim(self, worker_id: str, lease_s: float,
              kernel_version: str | None = None) -> JobRecord | None:
        """Atomically take the next queued job (highest priority, then oldest) for worker_id
        with a lease of lease_s seconds; only jobs of kernel_version when given."""
        now = time.time()
        with self._read() as c:  # idle workers poll: take the write lock only when there is work
            work = c.execute("SELECT EXISTS (SELECT 1 FROM jobs WHERE state = 'queued') OR "
                             "EXISTS (SELECT 1 FROM jobs WHERE state = 'running' AND "
                             "lease_expires < ?)", (now,)).fetchone()[0]
        if not work:
            return None
        with self._write() as c:
            self._requeue_expired(c, now)
            if kernel_version is None:
                row = c.execute("SELECT id FROM jobs WHERE state = 'queued' "
                                "ORDER BY priority DESC, id LIMIT 1").fetchone()
            else:
                row = c.execute("SELECT id FROM jobs WHERE state = 'queued' AND kernel_version "
                                "= ? ORDER BY priority DESC, id LIMIT 1",
                                (kernel_version,)).fetchone()
            if row is None:
                return None
            c.execute("UPDATE jobs SET state = 'running', lease_owner = ?, lease_expires = ?, "
                      "started_at = ?, updated_at = ?, progress_tau = 0, progress_collisions = 0 "
                      "WHERE id = ? AND state = 'queued'",
                      (worker_id, now + lease_s, now, now, row["id"]))
            c.execute("UPDATE workers SET job_id = ?, last_seen = ? WHERE id = ?",
                      (row["id"], now, worker_id))
            return self._get_job(c, row["id"])

    def renew(self, job_id: int, worker_id: str, lease_s: float, progress_tau: float,
              progress_collisions: int) -> LeaseStatus:
        """Extend the lease and store progress.  "ok", "cancelled" (stop now) or "lost" (the
        lease expired and the job was requeued or taken by another worker: stop, store
        nothing)."""
        now = time.time()
        with self._write() as c:
            n = c.execute("UPDATE jobs SET lease_expires = ?, progress_tau = ?, "
                          "progress_collisions = ?, updated_at = ? "
                          "WHERE id = ? AND state = 'running' AND lease_owner = ?",
                          (now + lease_s, float(progress_tau), int(progress_collisions), now,
                           int(job_id), worker_id)).rowcount
            if n == 1:
                return "ok"
            row = c.execute("SELECT state, lease_owner FROM jobs WHERE id = ?",
                            (int(job_id),)).fetchone()
        if row is not None and row["state"] == "cancelled":
            return "cancelled"
        return "lost"

    def complete(self, job_id: int, worker_id: str, result: JobResult) -> bool:
        """Store the results and mark the job done, in one transaction; False (nothing stored)
        if worker_id no longer holds the job."""
        now = time.time()
        jid = int(job_id)
        with self._write() as c:
            n = c.execute("UPDATE jobs SET state = 'done', summary = ?, error = NULL, "
                          "finished_at = ?, updated_at = ?, lease_owner = NULL, "
                          "lease_expires = NULL WHERE id = ? AND state = 'running' AND "
                          "lease_owner = ?",
                          (canonical_json(canonical_value(result.summary, nan_ok=True)), now,
                           now, jid, worker_id)).rowcount
            if n != 1:
                return False
            for table in ("curves", "histograms", "snapshots"):
                c.execute(f"DELETE FROM {table} WHERE job_id = ?", (jid,))
            c.executemany("INSERT INTO curves (job_id, name, data) VALUES (?, ?, ?)",
                          [(jid, name, _blob(a)) for name, a in result.curves.items()])
            c.executemany("INSERT INTO histograms (job_id, idx, tau, quantity, edges, counts, "
                          "excluded) VALUES (?, ?, ?, ?, ?, ?, ?)",
                          [(jid, i, float(h.tau), h.quantity, _blob(h.edges), _blob(h.counts),
                            int(h.excluded)) for i, h in enumerate(result.histograms)])
            c.executemany("INSERT INTO snapshots (job_id, idx, tau, n, v, w) "
                          "VALUES (?, ?, ?, ?, ?, ?)",
                          [(jid, i, float(s.tau), int(s.v.shape[0]), _blob(s.v), _blob(s.w))
                           for i, s in enumerate(result.snapshots)])
            c.execute("UPDATE workers SET job_id = NULL WHERE id = ?", (worker_id,))
        return True

    def fail(self, job_id: int, worker_id: str, error: str, retry: bool = False) -> str | None:
        """Record an error.  retry=True requeues with attempts + 1 while attempts stays below
        max_attempts; otherwise (or then) the job fails.  Returns the new state, or None if
        worker_id no longer holds the job."""
        now = time.time()
        with self._write() as c:
            row = c.execute("SELECT attempts FROM jobs WHERE id = ? AND state = 'running' AND "
                            "lease_owner = ?", (int(job_id), worker_id)).fetchone()
            if row is None:
                return None
            attempts = row["attempts"] + 1
            state = "queued" if retry and attempts < self.max_attempts else "failed"
            c.execute("UPDATE jobs SET state = ?, attempts = ?, error = ?, updated_at = ?, "
                      "finished_at = ?, lease_owner = NULL, lease_expires = NULL WHERE id = ?",
                      (state, attempts, str(error)[:4000], now,
                       now if state == "failed" else None, int(job_id)))
            c.execute("UPDATE workers SET job_id = NULL WHERE id = ?", (worker_id,))
        return state

    def release(self, job_id: int, worker_id: str) -> bool:
        """Hand a running job back to the queue unchanged (graceful worker stop)."""
        now = time.time()
        with self._write() as c:
            n = c.execute("UPDATE jobs SET state = 'queued', lease_owner = NULL, "
                          "lease_expires = NULL, progress_tau = 0, progress_collisions = 0, "
                          "updated_at = ? WHERE id = ? AND state = 'running' AND lease_owner = ?",
                          (now, int(job_id), worker_id)).rowcount
            c.execute("UPDATE workers SET job_id = NULL WHERE id = ?", (worker_id,))
        return n == 1

    # -- results ------------------------------------------------------------------------
    def get_curve(self, job_id: int) -> dict[str, np.ndarray] | None:
        with self._read() as c:
            rows = c.execute("SELECT name, data FROM curves WHERE job_id = ?",
                             (int(job_id),)).fetchall()
        if not rows:
            return None
        return {r["name"]: _array(r["data"]) for r in rows}

    def get_histograms(self, job_id: int) -> list[Histogram]:
        with self._read() as c:
            rows = c.execute("SELECT tau, quantity, edges, counts, excluded FROM histograms "
                             "WHERE job_id = ? ORDER BY idx", (int(job_id),)).fetchall()
        return [Histogram(r["tau"], r["quantity"], _array(r["edges"]), _array(r["counts"]),
                          r["excluded"]) for r in rows]

    def get_snapshots(self, job_id: int) -> list[Snapshot]:
        with self._read() as c:
            rows = c.execute("SELECT tau, n, v, w FROM snapshots WHERE job_id = ? ORDER BY idx",
                             (int(job_id),)).fetchall()
        return [Snapshot(r["tau"], _array(r["v"], (r["n"], 3)), _array(r["w"], (r["n"], 3)))
                for r in rows]

    # -- workers and health ---------------------------------------------------------------
    def heartbeat(self, worker_id: str, job_id: int | None = None) -> None:
        now = time.time()
        with self._write() as c:
            c.execute("INSERT INTO workers (id, pid, host, started_at, last_seen, job_id) "
                      "VALUES (?, ?, ?, ?, ?, ?) ON CONFLICT (id) DO UPDATE SET "
                      "last_seen = excluded.last_seen, job_id = excluded.job_id",
                      (worker_id, os.getpid(), socket.gethostname(), now, now, job_id))

    def remove_worker(self, worker_id: str) -> None:
        with self._write() as c:
            c.execute("DELETE FROM workers WHERE id = ?", (worker_id,))

    def workers_alive(self, within_s: float) -> list[WorkerRecord]:
        cutoff = time.time() - within_s
        with self._read() as c:
            rows = c.execute("SELECT id, pid, host, started_at, last_seen, job_id FROM workers "
                             "WHERE last_seen >= ? ORDER BY id", (cutoff,)).fetchall()
        return [WorkerRecord(r["id"], r["pid"], r["host"], r["started_at"], r["last_seen"],
                             r["job_id"]) for r in rows]

    def queue_depth(self) -> dict[str, int]:
        with self._read() as c:
            rows = c.execute("SELECT state, COUNT(*) AS n FROM jobs GROUP BY state").fetchall()
        out = {s: 0 for s in JOB_STATES}
        out.update({r["state"]: r["n"] for r in rows})
        return out

    def counts(self) -> dict[str, int]:
        """Row counts of every table (for tests that check a request left the database as it
        was)."""
        with self._read() as c:
            return {t: c.execute(f"SELECT COUNT(*) FROM {t}").fetchone()[0]
                    for t in ("sweeps", "jobs", "sweep_jobs", "curves", "histograms",
                              "snapshots")}


__all__ = ["Storage", "SQLiteStorage", "JobRecord", "SweepRecord", "SweepCreated", "JobResult",
           "Histogram", "Snapshot", "WorkerRecord", "MIGRATIONS", "SCHEMA_VERSION", "migrate",
           "schema_version", "JOB_STATES", "SWEEP_STATES", "MAX_ATTEMPTS"]
