"""The SQLite schema and its migrations.

``MIGRATIONS[i]`` takes the schema from version i to version i + 1; the version reached is kept
in ``PRAGMA user_version`` (in the database header, written in the same transaction as the step
it records).  Databases written before that kept it in a ``schema_version`` table (one row per
step); ``migrate`` moves its highest version into ``user_version`` and drops the table, in the
transaction of the first step it runs (or alone, when there is none).  The schema itself did not
change with that move (version 2).  Version 3 adds the sweeps' identities, version 4 the jobs'
reference keys.
"""
from __future__ import annotations

import json
import sqlite3
from typing import Callable, Iterable

from ..boltzmann import reference_key
from ..jobs import sweep_identity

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



def schema_v3(conn: sqlite3.Connection) -> None:
    """v3: each sweep's identity (jobs.sweep_identity of its stored spec and seed) in an indexed
    column, computed for the sweeps already stored, so that a sweep posted again is found; and
    an index that serves a search of the jobs in a state by finish time (done jobs, newest
    first: under 1 ms instead of about 90 ms with 100k jobs)."""
    conn.execute("ALTER TABLE sweeps ADD COLUMN identity TEXT NOT NULL DEFAULT ''")
    conn.executemany("UPDATE sweeps SET identity = ? WHERE id = ?",
                     [(sweep_identity(json.loads(spec), seed), sweep_id)
                      for sweep_id, spec, seed in conn.execute("SELECT id, spec, seed FROM sweeps")])
    conn.execute("CREATE INDEX sweeps_identity ON sweeps (identity)")
    conn.execute("CREATE INDEX jobs_state_finished ON jobs (state, finished_at)")


def schema_v4(conn: sqlite3.Connection) -> None:
    """v4: each job's reference key (boltzmann.reference_key of its parameters: its collision
    rule) in a column, computed for the jobs already stored, with the index (reference_key,
    state) that makes the search for the Boltzmann reference of a curve an index lookup (with
    100k jobs, an exact match on the parameters read every DSMC job)."""
    conn.execute("ALTER TABLE jobs ADD COLUMN reference_key TEXT NOT NULL DEFAULT ''")
    keys: dict[str, str] = {}  # the stored parameters' text -> its key: replicas share it

    def key_of(params: str) -> str:
        if params not in keys:
            keys[params] = reference_key(json.loads(params))
        return keys[params]

    conn.executemany("UPDATE jobs SET reference_key = ? WHERE id = ?",
                     [(key_of(params), job_id)
                      for job_id, params in conn.execute("SELECT id, params FROM jobs")])
    conn.execute("CREATE INDEX jobs_reference ON jobs (reference_key, state)")


#: MIGRATIONS[i] takes the schema from version i to version i + 1: a script, or a function run in
#: the step's transaction (for what SQL alone cannot compute)
MIGRATIONS: list[str | Callable[[sqlite3.Connection], None]] = [SCHEMA_V1, SCHEMA_V2, schema_v3,
                                                                 schema_v4]
SCHEMA_VERSION = len(MIGRATIONS)
#: the table that held the version before PRAGMA user_version did
LEGACY_VERSION_TABLE = "schema_version"


def _statements(script: str) -> Iterable[str]:
    return (s.strip() for s in script.split(";") if s.strip())


def _legacy_version(conn: sqlite3.Connection) -> int | None:
    """The highest version in the legacy version table, None if there is no such table."""
    if conn.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?",
                    (LEGACY_VERSION_TABLE,)).fetchone() is None:
        return None
    row = conn.execute(f"SELECT MAX(version) FROM {LEGACY_VERSION_TABLE}").fetchone()
    return int(row[0] or 0)


def schema_version(conn: sqlite3.Connection) -> int:
    """The schema version of the database: PRAGMA user_version, or that of the legacy version
    table in a database written before (0 for an empty database)."""
    legacy = _legacy_version(conn)
    return legacy if legacy is not None else int(conn.execute("PRAGMA user_version").fetchone()[0])


def _known_version(conn: sqlite3.Connection) -> int:
    """schema_version; RuntimeError if the database is newer than this code."""
    current = schema_version(conn)
    if current > SCHEMA_VERSION:
        raise RuntimeError(f"database schema version {current} is newer than this code "
                           f"({SCHEMA_VERSION}); upgrade roughgas_service")
    return current


def migrate(conn: sqlite3.Connection, target: int = SCHEMA_VERSION,
            lock_wait_s: float | None = None) -> int:
    """Bring the database to schema version ``target``, one step a transaction (``conn`` in
    autocommit mode, isolation_level None).  Returns the version reached; RuntimeError if the
    database is newer than this code.

    Safe when several processes open a database at once: the version is read first without the
    write lock (in WAL mode a read never waits for the writer), and when there is nothing to do
    the lock is not taken at all; otherwise each step re-reads the version under the write lock,
    and while it waits for that lock (held by another process running a step, which may take
    minutes on a large database) the connection's busy timeout is ``lock_wait_s`` (default: left
    as it is), set back to what it was when this returns."""
    if target > SCHEMA_VERSION:
        raise ValueError(f"schema version {target} is newer than this code ({SCHEMA_VERSION})")
    current = _known_version(conn)
    if current >= target and _legacy_version(conn) is None:
        return current
    busy_ms = int(conn.execute("PRAGMA busy_timeout").fetchone()[0])
    if lock_wait_s is not None:
        conn.execute(f"PRAGMA busy_timeout = {max(1, round(lock_wait_s * 1000)):d}")
    try:
        while True:
            conn.execute("BEGIN IMMEDIATE")
            try:
                current = _known_version(conn)
                if _legacy_version(conn) is not None:
                    conn.execute(f"DROP TABLE {LEGACY_VERSION_TABLE}")
                    conn.execute(f"PRAGMA user_version = {current:d}")
                if current >= target:
                    conn.execute("COMMIT")
                    return current
                step = MIGRATIONS[current]
                if callable(step):
                    step(conn)
                else:
                    for stmt in _statements(step):
                        conn.execute(stmt)
                conn.execute(f"PRAGMA user_version = {current + 1:d}")
                conn.execute("COMMIT")
            except BaseException:
                conn.execute("ROLLBACK")
                raise
    finally:
        conn.execute(f"PRAGMA busy_timeout = {busy_ms:d}")


__all__ = ["MIGRATIONS", "SCHEMA_VERSION", "migrate", "schema_version"]
