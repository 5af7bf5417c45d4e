"""Storage of sweeps, jobs and results, and the job queue: the only package that speaks SQL.

Two interfaces (typing.Protocol), each with the records it passes (records.py):

- ``JobQueue`` (job_queue.py): claim, renew, complete, fail, release, release_owned,
  requeue_expired, changed, heartbeat, remove_worker, close; what a worker or an executor needs;
- ``Catalog`` (catalog.py): create_sweep, get_sweep, list_sweeps, cancel_sweep, list_sweep_jobs,
  find_jobs, get_job, cancel_job, get_curve, get_curves, get_histograms, get_snapshots,
  workers_alive, queue_depth, health, schema_version, close; what the API and the reports need.

``SQLiteStorage`` (sqlite.py) implements both over one SQLite file, with the schema and its
migrations in schema.py and the SQL of a job search in search.py.  A second backend implements
either alone: a distributed executor a JobQueue, a server database both.  Every backend reports an unusable store (disk full, read-only,
...) as ``StorageUnavailable``.  The rules that are not queries (job and sweep identity, progress,
a sweep's state, search filters, health) are pure functions in jobs.py.
"""
from __future__ import annotations

from .catalog import Catalog
from .job_queue import JobQueue
from .records import (Histogram, JobRecord, JobResult, LeaseStatus, ServiceHealth, Snapshot,
                      StorageUnavailable, SweepCancelled, SweepCreated, SweepRecord, WorkerRecord)
from .schema import SCHEMA_VERSION
from .sqlite import SQLiteStorage

__all__ = ["JobQueue", "Catalog", "SQLiteStorage", "StorageUnavailable", "JobRecord",
           "SweepRecord", "SweepCreated", "SweepCancelled", "JobResult", "Histogram", "Snapshot",
           "WorkerRecord", "ServiceHealth", "LeaseStatus", "SCHEMA_VERSION"]
