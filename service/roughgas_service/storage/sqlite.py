"""``SQLiteStorage``: the JobQueue and the Catalog over one SQLite file.

Conventions: WAL journal (readers never block the writer), ``synchronous=NORMAL``, a busy
timeout (default 10 s) on every connection, one connection per thread and process, every write in
a short ``BEGIN IMMEDIATE`` transaction (the write lock is taken up front, so a transaction never
has to upgrade a read lock, which is what produces "database is locked" under load), every value
bound as a parameter.  Arrays are stored as little-endian float64 BLOBs.  A list of ids
(``IN (?, ...)``) is bound in chunks that fit the connection's limit of bound parameters per
statement (``SQLITE_LIMIT_VARIABLE_NUMBER``: 32766 in SQLite's own builds since 3.32, 999 before,
250000 in Debian 12's; ``max_variables`` lowers it), each chunk one statement of the same read
transaction, so a sweep of any size is read at once.

Errors of the environment (disk full, read-only or unopenable database, I/O errors, a lock held
beyond the busy timeout, or beyond the migration timeout when opening a store whose schema needs a
migration) leave every call as ``StorageUnavailable`` after its transaction was rolled back; any
other sqlite3 error is a bug and stays as it is.

Workers unseen for ``worker_expiry_s`` (default WORKER_EXPIRY_S) are deleted by every heartbeat,
so the rows of dead workers do not pile up (a live worker deleted by mistake comes back at its
next heartbeat).
"""
from __future__ import annotations

import json
import os
import socket
import sqlite3
import threading
import time
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any, Iterable, Iterator, NamedTuple, Sequence

import numpy as np

from ..boltzmann import reference_key
from ..jobs import (FINISHED, JOB_STATES, JobFilters, JobSort, JobSpec, canonical_json,
                    canonical_value, job_progress, service_status, sweep_identity,
                    sweep_progress, sweep_state)
from ..params import LATER_DEFAULTS
from ..settings import Settings
from .job_queue import MAX_ATTEMPTS
from .records import (Histogram, JobRecord, JobResult, LeaseStatus, ServiceHealth, Snapshot,
                      StorageUnavailable, SweepCancelled, SweepCreated, SweepRecord, WorkerRecord)
from .schema import migrate, schema_version
from .search import order_clause, where_clause

#: rows of workers unseen this long are deleted (about 20 leases and 300 heartbeats by default)
WORKER_EXPIRY_S = 600.0


def _default(setting: str) -> Any:
    """The default of a setting a store is opened with (SQLiteStorage.from_settings)."""
    return Settings.model_fields[setting].default


#: sqlite3 primary error codes that mean the store cannot be used now: kind, words
_UNAVAILABLE = {
    sqlite3.SQLITE_FULL: ("full", "the disk is full"),
    sqlite3.SQLITE_READONLY: ("read-only", "the database is read-only"),
    sqlite3.SQLITE_CANTOPEN: ("cannot-open", "the database cannot be opened (a missing folder, "
                              "no permission or a read-only file system)"),
    sqlite3.SQLITE_PERM: ("permission", "access to the database is denied"),
    sqlite3.SQLITE_IOERR: ("io", "an I/O error (the disk may be full or gone)"),
    sqlite3.SQLITE_BUSY: ("busy", "another process held the database lock beyond the busy "
                          "timeout"),
}


@contextmanager
def _unavailable_as_such(path: str, busy: str | None = None) -> Iterator[None]:
    """Turn the sqlite3 errors of _UNAVAILABLE into StorageUnavailable (``busy``: other words
    for a lock held too long)."""
    try:
        yield
    except sqlite3.Error as exc:
        code = getattr(exc, "sqlite_errorcode", None)
        if code is None or (code & 0xFF) not in _UNAVAILABLE:
            raise
        kind, words = _UNAVAILABLE[code & 0xFF]
        raise StorageUnavailable(path, kind, f"{busy if busy and kind == 'busy' else words}: "
                                 f"{exc}") from exc


# ------------------------------------------------------------------------- helpers
def _blob(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a, dtype="<f8").tobytes()


def _array(b: bytes, shape: tuple[int, ...] | None = None) -> np.ndarray:
    a = np.frombuffer(b, dtype="<f8").astype(np.float64)
    return a.reshape(shape) if shape else a


#: the columns of the jobs table that a JobRecord is made of (_job)
_JOB_FIELDS = ("id", "identity", "param_hash", "params", "seed", "kernel_version", "state",
               "attempts", "priority", "lease_owner", "lease_expires", "progress_tau",
               "progress_collisions", "error", "summary", "created_at", "started_at",
               "finished_at", "updated_at", "reference_key")


def _job_columns(table: str, has_reference_key: bool) -> str:
    """The select list of _JOB_FIELDS from ``table`` (a name or an alias); the reference key as
    NULL in a database below schema 4 (opened read-only: not migrated), which has no column."""
    return ", ".join("NULL AS reference_key" if f == "reference_key" and not has_reference_key
                     else f"{table}.{f}" for f in _JOB_FIELDS)


def _marks(n: int) -> str:
    """The placeholders of n bound values: "?,?,...,?"."""
    return ",".join("?" * n)


def _chunks(c: sqlite3.Connection, values: Iterable[Any], reserved: int = 0
            ) -> Iterator[list[Any]]:
    """``values`` in consecutive slices, in order, each small enough to be bound in one
    statement beside ``reserved`` other parameters (the connection's
    SQLITE_LIMIT_VARIABLE_NUMBER: the module docstring)."""
    size = max(1, c.getlimit(sqlite3.SQLITE_LIMIT_VARIABLE_NUMBER) - reserved)
    values = list(values)
    for start in range(0, len(values), size):
        yield values[start:start + size]


def _with_later_defaults(params: dict[str, Any]) -> dict[str, Any]:
    for name, default in LATER_DEFAULTS.items():
        params.setdefault(name, default)
    return params


def _job(row: sqlite3.Row) -> JobRecord:
    """The record of a jobs row; its params with every parameter added later (LATER_DEFAULTS)
    that the row leaves out at its default written in (method "edmd"); its reference key as
    stored (computed here only for a database below schema 4 opened read-only)."""
    stored = json.loads(row["params"])
    key = row["reference_key"]
    return JobRecord(
        id=row["id"], identity=row["identity"], param_hash=row["param_hash"],
        reference_key=reference_key(stored) if key is None else key,
        params=_with_later_defaults(stored), seed=row["seed"],
        kernel_version=row["kernel_version"],
        state=row["state"], attempts=row["attempts"], priority=row["priority"],
        lease_owner=row["lease_owner"], lease_expires=row["lease_expires"],
        progress_tau=row["progress_tau"], progress_collisions=row["progress_collisions"],
        error=row["error"], summary=json.loads(row["summary"]) if row["summary"] else None,
        created_at=row["created_at"], started_at=row["started_at"],
        finished_at=row["finished_at"], updated_at=row["updated_at"])


class _NewJob(NamedTuple):
    """A job spec with what storing it takes (JobSpec.stored)."""
    spec: JobSpec
    params_json: str
    param_hash: str
    identity: str

    @classmethod
    def of(cls, spec: JobSpec) -> "_NewJob":
        return cls(spec, *spec.stored())


#: a sweep's state in SQL over the columns of _SWEEP_SELECT: the form of jobs.sweep_state that
#: list_sweeps filters by (the records take their state from jobs.sweep_state itself;
#: test_storage checks that the two agree on every combination of counts)
SWEEP_STATE_SQL = """CASE
    WHEN n_done = n_total THEN 'done'
    WHEN cancelled THEN 'cancelled'
    WHEN n_running > 0 OR (n_queued > 0 AND n_queued < n_total) THEN 'running'
    WHEN n_queued = n_total THEN 'queued'
    WHEN n_failed > 0 THEN 'failed'
    ELSE 'cancelled'
END"""

#: sweeps with their job counts (n_total, n_queued, ... one column a state) and state; {jobs_of}
#: narrows the counted jobs (to one sweep's, so that reading one sweep does not aggregate the
#: jobs of every sweep in the database)
_SWEEP_SELECT_TEMPLATE = f"""
WITH c AS (
    SELECT sj.sweep_id AS sweep_id, COUNT(*) AS n_total,
           {", ".join(f"SUM(j.state = '{state}') AS n_{state}" for state in JOB_STATES)}
    FROM sweep_jobs sj JOIN jobs j ON j.id = sj.job_id
    {{jobs_of}}
    GROUP BY sj.sweep_id
), s AS (
    SELECT sweeps.*, c.*, {SWEEP_STATE_SQL} AS state
    FROM sweeps JOIN c ON c.sweep_id = sweeps.id
)
SELECT * FROM s
"""
_SWEEP_SELECT = _SWEEP_SELECT_TEMPLATE.format(jobs_of="")
_ONE_SWEEP_SELECT = _SWEEP_SELECT_TEMPLATE.format(jobs_of="WHERE sj.sweep_id = :sweep_id")


class SQLiteStorage:
    """The JobQueue and the Catalog over one SQLite file, created with its folder if missing
    and migrated to the current schema; ``read_only`` opens an existing file for reading alone
    (no migration; every write raises StorageUnavailable).  While the schema needs a migration,
    opening waits for the write lock up to ``migration_timeout_s`` instead of the busy timeout
    (another process opening the file at the same time may be running a long step), then the
    busy timeout applies again.  ``max_variables`` lowers the bound parameters a statement may
    have below the SQLite build's limit (as a build with a smaller limit would; the lists of ids
    are bound in chunks that fit it)."""

    def __init__(self, path: str | os.PathLike = _default("db"),
                 busy_timeout_s: float = _default("busy_timeout_s"),
                 max_attempts: int = MAX_ATTEMPTS, read_only: bool = False,
                 worker_expiry_s: float = WORKER_EXPIRY_S, max_variables: int | None = None,
                 migration_timeout_s: float = _default("migration_timeout_s")):
        self.path = os.fspath(path)
        self.busy_timeout_s = float(busy_timeout_s)
        self.migration_timeout_s = float(migration_timeout_s)
        self.max_attempts = int(max_attempts)
        self.read_only = bool(read_only)
        self.worker_expiry_s = float(worker_expiry_s)
        self.max_variables = max_variables
        self._local = threading.local()
        self._all: list[sqlite3.Connection] = []
        self._lock = threading.Lock()
        if self.path != ":memory:" and not self.read_only:
            folder = os.path.dirname(os.path.abspath(self.path))
            try:
                os.makedirs(folder, exist_ok=True)
            except OSError as exc:
                raise StorageUnavailable(self.path, "cannot-open",
                                         f"its folder cannot be created: {exc}") from exc
        conn = self._conn()  # fails here, not at the first call, if the file cannot be opened
        try:
            keyed = self._migrated(conn) >= 4
        except BaseException:
            self.close()
            raise
        self._job_columns = _job_columns("jobs", keyed)
        self._sweep_job_columns = _job_columns("j", keyed)  # of list_sweep_jobs' join

    def _migrated(self, conn: sqlite3.Connection) -> int:
        """The schema version after bringing the database to the current one (unless read-only);
        while a migration is needed the write lock is waited for up to migration_timeout_s."""
        with _unavailable_as_such(self.path):
            if self.read_only:
                return schema_version(conn)
            conn.execute("PRAGMA journal_mode = WAL")
        with _unavailable_as_such(self.path, busy=(
                "another process held the database lock beyond the migration timeout "
                f"({self.migration_timeout_s:g} s, ROUGHGAS_MIGRATION_TIMEOUT_S) while the "
                "schema needed a migration")):
            return migrate(conn, lock_wait_s=self.migration_timeout_s)

    @classmethod
    def from_settings(cls, settings: Settings) -> "SQLiteStorage":
        """The store at ``settings.db`` with its busy and migration timeouts, as the server,
        its workers, the dispatcher and the app open it."""
        return cls(settings.db, busy_timeout_s=settings.busy_timeout_s,
                   migration_timeout_s=settings.migration_timeout_s)

    # -- connections and transactions ----------------------------------------------------
    def _conn(self) -> sqlite3.Connection:
        conn = getattr(self._local, "conn", None)
        if conn is not None and self._local.pid == os.getpid():
            return conn
        target, uri = self.path, False
        if self.read_only:
            target, uri = Path(self.path).absolute().as_uri() + "?mode=ro", True
        with _unavailable_as_such(self.path):
            conn = sqlite3.connect(target, timeout=self.busy_timeout_s, isolation_level=None,
                                   check_same_thread=False, uri=uri)
            conn.row_factory = sqlite3.Row
            conn.execute(f"PRAGMA busy_timeout = {int(self.busy_timeout_s * 1000)}")
            conn.execute("PRAGMA synchronous = NORMAL")
            conn.execute("PRAGMA foreign_keys = ON")
            if self.max_variables is not None:
                conn.setlimit(sqlite3.SQLITE_LIMIT_VARIABLE_NUMBER, int(self.max_variables))
        self._local.conn, self._local.pid = conn, os.getpid()
        self._local.data_version = None  # per connection (``changed``)
        with self._lock:
            self._all.append(conn)
        return conn

    @contextmanager
    def _write(self) -> Iterator[sqlite3.Connection]:
        """One write transaction: committed at the end of the block, rolled back if the block
        or the commit fails (a full disk may fail either)."""
        with _unavailable_as_such(self.path):
            conn = self._conn()
            conn.execute("BEGIN IMMEDIATE")
            try:
                yield conn
                conn.execute("COMMIT")
            except BaseException:
                if conn.in_transaction:
                    with suppress(sqlite3.Error):
                        conn.execute("ROLLBACK")
                raise

    @contextmanager
    def _read(self) -> Iterator[sqlite3.Connection]:
        """One read transaction: a consistent snapshot for several SELECTs."""
        with _unavailable_as_such(self.path):
            conn = self._conn()
            conn.execute("BEGIN")
            try:
                yield conn
            finally:
                conn.execute("COMMIT")

    def close(self) -> None:
        with self._lock:
            for conn in self._all:
                with suppress(sqlite3.Error):
                    conn.close()
            self._all.clear()
        self._local = threading.local()

    @property
    def schema_version(self) -> int:
        with self._read() as c:
            return schema_version(c)

    # -- sweeps -------------------------------------------------------------------------
    def create_sweep(self, spec: dict[str, Any], seed: int, priority: int,
                     jobs: Sequence[JobSpec], force: bool = False) -> SweepCreated:
        prepared = [_NewJob.of(j) for j in jobs]
        identity = sweep_identity(spec, seed)
        spec_json = canonical_json(canonical_value(spec))
        with self._write() as c:
            found = [None if force else self._reusable_job(c, j.identity) for j in prepared]
            existing = None if force else self._same_sweep(c, identity, found)
            if existing is not None:
                self._reprioritise(c, existing, spec_json, priority)
                return SweepCreated(sweep=self._one_sweep(c, existing), new=0, reused=len(found),
                                    job_ids=[row["id"] for row in found], existing=True)
            sweep_id = c.execute("INSERT INTO sweeps (created_at, spec, seed, priority, cancelled, "
                                 "n_jobs, identity) VALUES (?, ?, ?, ?, 0, ?, ?)",
                                 (time.time(), spec_json, int(seed), int(priority),
                                  len(prepared), identity)).lastrowid
            job_ids, new = self._fill_sweep(c, sweep_id, prepared, found, force)
            sweep = self._one_sweep(c, sweep_id)
        return SweepCreated(sweep=sweep, new=new, reused=len(job_ids) - new, job_ids=job_ids)

    def _fill_sweep(self, c: sqlite3.Connection, sweep_id: int, prepared: list["_NewJob"],
                    found: list, force: bool) -> tuple[list[int], int]:
        """Place the jobs of a new sweep in order, reusing those found (and, unless force, a job
        this call created for an identity the grid repeats); their ids and the number created."""
        now = time.time()
        made: dict[str, int] = {}
        keys: dict[str, str] = {}  # param_hash -> reference key: replicas share it
        job_ids: list[int] = []
        new = 0
        for pos, (job, row) in enumerate(zip(prepared, found)):
            if row is None and not force and job.identity in made:
                row = {"id": made[job.identity], "priority": job.spec.priority}
            if row is None and job.param_hash not in keys:
                keys[job.param_hash] = reference_key(job.spec.params)
            job_id = self._place_job(c, job, row, now, keys.get(job.param_hash, ""))
            if row is None:
                made[job.identity], new = job_id, new + 1
            c.execute("INSERT INTO sweep_jobs (sweep_id, position, job_id, reused) "
                      "VALUES (?, ?, ?, ?)", (sweep_id, pos, job_id, int(row is not None)))
            job_ids.append(job_id)
        return job_ids, new

    @staticmethod
    def _reusable_job(c: sqlite3.Connection, identity: str) -> sqlite3.Row | None:
        """The newest queued, running or done job of this identity (id, priority)."""
        return c.execute("SELECT id, priority FROM jobs WHERE identity = ? AND state IN "
                         "('queued', 'running', 'done') ORDER BY id DESC LIMIT 1",
                         (identity,)).fetchone()

    @staticmethod
    def _place_job(c: sqlite3.Connection, job: "_NewJob", reused: Any, now: float,
                   key: str) -> int:
        """The id of the job at one position of a new sweep: the reused one (raised to the
        job's priority if that is higher) or a new queued job (with reference key ``key``)."""
        if reused is not None:
            if job.spec.priority > reused["priority"]:
                c.execute("UPDATE jobs SET priority = ? WHERE id = ?",
                          (job.spec.priority, reused["id"]))
            return int(reused["id"])
        return int(c.execute(
            "INSERT INTO jobs (identity, param_hash, params, seed, kernel_version, state, "
            "attempts, priority, reference_key, created_at, updated_at) VALUES (?, ?, ?, ?, ?, "
            "'queued', 0, ?, ?, ?, ?)", (job.identity, job.param_hash, job.params_json,
                                          int(job.spec.seed), job.spec.kernel_version,
                                          int(job.spec.priority), key, now,
                                          now)).lastrowid)

    @staticmethod
    def _same_sweep(c: sqlite3.Connection, identity: str, found: list) -> int | None:
        """The newest sweep, not cancelled, of this identity that holds exactly the jobs found
        (every position reused, in order); None if some position needs a new job or no sweep
        holds these."""
        if any(row is None for row in found):
            return None
        ids = [row["id"] for row in found]
        for (sweep_id,) in c.execute("SELECT id FROM sweeps WHERE identity = ? AND cancelled = 0 "
                                     "AND n_jobs = ? ORDER BY id DESC",
                                     (identity, len(ids))).fetchall():
            held = [r[0] for r in c.execute("SELECT job_id FROM sweep_jobs WHERE sweep_id = ? "
                                            "ORDER BY position", (sweep_id,))]
            if held == ids:
                return int(sweep_id)
        return None

    @staticmethod
    def _reprioritise(c: sqlite3.Connection, sweep_id: int, spec_json: str,
                      priority: int) -> None:
        """A sweep posted again with another priority takes it (and the spec as posted); each
        of its unfinished jobs gets the highest priority of the sweeps, not cancelled, that
        hold it."""
        if c.execute("UPDATE sweeps SET priority = ?, spec = ? WHERE id = ? AND priority != ?",
                     (int(priority), spec_json, sweep_id, int(priority))).rowcount == 0:
            return
        c.execute("UPDATE jobs SET priority = (SELECT MAX(s.priority) FROM sweep_jobs sj JOIN "
                  "sweeps s ON s.id = sj.sweep_id WHERE sj.job_id = jobs.id AND s.cancelled = 0) "
                  "WHERE state IN ('queued', 'running') AND id IN (SELECT job_id FROM sweep_jobs "
                  "WHERE sweep_id = ?)", (sweep_id,))

    def _one_sweep(self, c: sqlite3.Connection, sweep_id: int) -> SweepRecord | None:
        rows = self._sweep_records(c, c.execute(_ONE_SWEEP_SELECT + "WHERE id = :sweep_id",
                                                {"sweep_id": int(sweep_id)}).fetchall())
        return rows[0] if rows else None

    def _sweeps(self, c: sqlite3.Connection, where: str, args: tuple,
                tail: str = "") -> list[SweepRecord]:
        return self._sweep_records(c, c.execute(_SWEEP_SELECT + where + " " + tail,
                                                args).fetchall())

    def _sweep_records(self, c: sqlite3.Connection, rows: list) -> list[SweepRecord]:
        """SweepRecords of rows of _SWEEP_SELECT; state and progress by the rules of jobs.py."""
        if not rows:
            return []
        ids = [r["id"] for r in rows]
        running: dict[int, list[float]] = {i: [] for i in ids}
        for chunk in _chunks(c, ids):
            for r in c.execute(
                    f"SELECT sj.sweep_id, j.progress_tau, json_extract(j.params, '$.tau_max') "
                    f"AS tau_max FROM sweep_jobs sj JOIN jobs j ON j.id = sj.job_id WHERE "
                    f"j.state = 'running' AND sj.sweep_id IN ({_marks(len(chunk))})", chunk):
                running[r["sweep_id"]].append(job_progress("running", r["progress_tau"],
                                                           r["tau_max"]))
        out = []
        for r in rows:
            counts = {state: r[f"n_{state}"] for state in JOB_STATES}
            spec = json.loads(r["spec"])
            # a database opened read-only below schema 3 has no identity column: computed so
            identity = r["identity"] if "identity" in r.keys() else sweep_identity(spec, r["seed"])
            out.append(SweepRecord(
                id=r["id"], created_at=r["created_at"], spec=spec, seed=r["seed"],
                priority=r["priority"], cancelled=bool(r["cancelled"]), n_jobs=r["n_jobs"],
                counts=counts, state=sweep_state(counts, bool(r["cancelled"])),
                progress=sweep_progress(counts, running[r["id"]]), identity=identity))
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

    def cancel_sweep(self, sweep_id: int) -> SweepCancelled | None:
        """Mark the sweep cancelled and cancel its queued and running jobs, except those that
        another sweep, not cancelled, also points to (they go on for that sweep); a finished
        sweep is left as it is."""
        now = time.time()
        with self._write() as c:
            before = self._one_sweep(c, sweep_id)
            if before is None:
                return None
            if before.state in FINISHED:
                return SweepCancelled(**vars(before), changed=False, jobs_cancelled=0)
            c.execute("UPDATE sweeps SET cancelled = 1 WHERE id = ?", (int(sweep_id),))
            n = c.execute(
                "UPDATE jobs SET state = 'cancelled', finished_at = ?, updated_at = ?, "
                "error = COALESCE(error, 'cancelled with sweep ' || ?) "
                "WHERE state IN ('queued', 'running') "
                "AND id IN (SELECT job_id FROM sweep_jobs WHERE sweep_id = ?) "
                "AND NOT EXISTS (SELECT 1 FROM sweep_jobs o JOIN sweeps s ON s.id = o.sweep_id "
                "WHERE o.job_id = jobs.id AND o.sweep_id != ? AND s.cancelled = 0)",
                (now, now, int(sweep_id), int(sweep_id), int(sweep_id))).rowcount
            return SweepCancelled(**vars(self._one_sweep(c, sweep_id)), changed=True,
                                  jobs_cancelled=n)

    def list_sweep_jobs(self, sweep_id: int, state: str | None = None, limit: int = 50,
                        offset: int = 0) -> tuple[list[JobRecord], int]:
        cond, args = "sj.sweep_id = ?", [int(sweep_id)]
        if state:
            cond += " AND j.state = ?"
            args.append(state)
        with self._read() as c:
            total = c.execute(f"SELECT COUNT(*) FROM sweep_jobs sj JOIN jobs j ON j.id = "
                              f"sj.job_id WHERE {cond}", args).fetchone()[0]
            rows = c.execute(f"SELECT {self._sweep_job_columns} FROM sweep_jobs sj JOIN jobs j "
                             f"ON j.id = sj.job_id WHERE {cond} ORDER BY sj.position LIMIT ? "
                             f"OFFSET ?",
                             args + [int(limit), int(offset)]).fetchall()
            jobs = self._with_sweep_ids(c, [_job(r) for r in rows])
        return jobs, int(total)

    @staticmethod
    def _with_sweep_ids(c: sqlite3.Connection, jobs: list[JobRecord]) -> list[JobRecord]:
        """The jobs, each with the ids of the sweeps holding it (in order); a job listed twice
        (a grid that repeats it) is two records, each given them."""
        by_id: dict[int, list[JobRecord]] = {}
        for job in jobs:
            by_id.setdefault(job.id, []).append(job)
        for chunk in _chunks(c, by_id):
            for r in c.execute(f"SELECT DISTINCT job_id, sweep_id FROM sweep_jobs WHERE "
                               f"job_id IN ({_marks(len(chunk))}) ORDER BY sweep_id", chunk):
                for job in by_id[r[0]]:
                    job.sweep_ids.append(r[1])
        return jobs

    def find_jobs(self, filters: JobFilters | None = None, sort: JobSort | None = None,
                  limit: int = 50, offset: int = 0) -> tuple[list[JobRecord], int]:
        args: dict[str, Any] = {}
        where = where_clause(filters or JobFilters(), args)
        order = order_clause(sort or JobSort(), args)
        with self._read() as c:
            # the page's ids first: sorting ids alone is about 5 times faster than whole rows
            ids = [r[0] for r in c.execute(f"SELECT id FROM jobs WHERE {where} ORDER BY {order} "
                                           f"LIMIT :limit OFFSET :offset",
                                           dict(args, limit=int(limit), offset=int(offset)))]
            if len(ids) < limit and (ids or offset == 0):  # the last page: no count needed
                total = int(offset) + len(ids)
            else:
                total = c.execute(f"SELECT COUNT(*) FROM jobs WHERE {where}", args).fetchone()[0]
            by_id = {r["id"]: _job(r) for chunk in _chunks(c, ids) for r in c.execute(
                f"SELECT {self._job_columns} FROM jobs WHERE id IN ({_marks(len(chunk))})",
                chunk)}
            jobs = self._with_sweep_ids(c, [by_id[i] for i in ids])
        return jobs, int(total)

    # -- jobs ---------------------------------------------------------------------------
    def get_job(self, job_id: int) -> JobRecord | None:
        with self._read() as c:
            return self._get_job(c, job_id)

    def _get_job(self, c: sqlite3.Connection, job_id: int) -> JobRecord | None:
        row = c.execute(f"SELECT {self._job_columns} FROM jobs WHERE id = ?",
                        (int(job_id),)).fetchone()
        return None if row is None else self._with_sweep_ids(c, [_job(row)])[0]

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
        with _unavailable_as_such(self.path):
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

    def release_owned(self, worker_id: str) -> list[int]:
        now = time.time()
        with self._write() as c:
            ids = [r[0] for r in c.execute("SELECT id FROM jobs WHERE state = 'running' AND "
                                           "lease_owner = ? ORDER BY id", (worker_id,))]
            c.execute("UPDATE jobs SET state = 'queued', lease_owner = NULL, "
                      "lease_expires = NULL, progress_tau = 0, progress_collisions = 0, "
                      "updated_at = ? WHERE state = 'running' AND lease_owner = ?",
                      (now, worker_id))
            c.execute("UPDATE workers SET job_id = NULL WHERE id = ?", (worker_id,))
        return ids

    # -- results ------------------------------------------------------------------------
    def get_curve(self, job_id: int) -> dict[str, np.ndarray] | None:
        return self.get_curves([job_id]).get(int(job_id))

    def get_curves(self, job_ids: Sequence[int], names: Sequence[str] | None = None
                   ) -> dict[int, dict[str, np.ndarray]]:
        """The curves of several jobs in one read transaction, the ids bound in chunks (module
        docstring); in the order of ``job_ids`` (an id given twice once, at its first place)."""
        ids = list(dict.fromkeys(int(i) for i in job_ids))
        wanted = [] if names is None else [str(n) for n in names]
        only = "" if names is None else f" AND name IN ({_marks(len(wanted))})"
        found: dict[int, dict[str, np.ndarray]] = {}
        with self._read() as c:
            for chunk in _chunks(c, ids, reserved=len(wanted)):
                for r in c.execute(f"SELECT job_id, name, data FROM curves WHERE job_id IN "
                                   f"({_marks(len(chunk))}){only}", chunk + wanted):
                    found.setdefault(r["job_id"], {})[r["name"]] = _array(r["data"])
        return {i: found[i] for i in ids if i in found}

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
        """Announce worker_id (this process on this host) and delete the rows of workers unseen
        for worker_expiry_s."""
        now = time.time()
        with self._write() as c:
            c.execute("INSERT INTO workers (id, pid, host, started_at, last_seen, job_id) "
                      "VALUES (?, ?, ?, ?, ?, ?) ON CONFLICT (id) DO UPDATE SET "
                      "last_seen = excluded.last_seen, job_id = excluded.job_id",
                      (worker_id, os.getpid(), socket.gethostname(), now, now, job_id))
            c.execute("DELETE FROM workers WHERE last_seen < ?", (now - self.worker_expiry_s,))

    def remove_worker(self, worker_id: str) -> None:
        with self._write() as c:
            c.execute("DELETE FROM workers WHERE id = ?", (worker_id,))

    def workers_alive(self, within_s: float) -> list[WorkerRecord]:
        cutoff = time.time() - within_s
        with self._read() as c:
            return self._workers(c, cutoff)

    @staticmethod
    def _workers(c: sqlite3.Connection, cutoff: float) -> list[WorkerRecord]:
        rows = c.execute("SELECT id, pid, host, started_at, last_seen, job_id FROM workers "
                         "WHERE last_seen >= ? ORDER BY id", (cutoff,)).fetchall()
        return [WorkerRecord(r["id"], r["pid"], r["host"], r["started_at"], r["last_seen"],
                             r["job_id"]) for r in rows]

    def queue_depth(self) -> dict[str, int]:
        with self._read() as c:
            return self._queue_depth(c)

    @staticmethod
    def _queue_depth(c: sqlite3.Connection) -> dict[str, int]:
        """Jobs by state: one indexed count a state (4 times faster than GROUP BY state, which
        reads the whole index: 3 ms instead of 13 ms with 100k jobs)."""
        counts = c.execute("SELECT " + ", ".join(["(SELECT COUNT(*) FROM jobs WHERE state = ?)"]
                                                 * len(JOB_STATES)), JOB_STATES).fetchone()
        return dict(zip(JOB_STATES, map(int, counts)))

    def health(self, within_s: float) -> ServiceHealth:
        cutoff = time.time() - within_s
        with self._read() as c:
            jobs = self._queue_depth(c)
            workers = self._workers(c, cutoff)
        return ServiceHealth(status=service_status(jobs, len(workers)), jobs=jobs,
                             workers=workers)


__all__ = ["SQLiteStorage", "WORKER_EXPIRY_S"]
