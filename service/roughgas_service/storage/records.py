"""The values that cross the storage interfaces, and the one error every backend raises when it
cannot be used.  Plain dataclasses: no SQL, no I/O (a JobQueue backend that is not SQLite, such
as a Dask executor, imports these alone)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

#: what ``JobQueue.renew`` answers: go on, stop (the job was cancelled), or stop and store
#: nothing (the lease expired and the job was requeued or taken by another worker)
LeaseStatus = Literal["ok", "cancelled", "lost"]


class StorageUnavailable(Exception):
    """The store cannot be used now: the disk is full, the database is read-only or cannot be
    opened, an I/O error, or another process held its lock beyond the busy timeout.  Nothing was
    changed by the call that raised it (its transaction was rolled back), so it may be retried
    as it is once the cause is gone (the API answers 503; a worker waits and retries without
    spending the job's attempts).  ``kind`` names the cause ("full", "read-only", "cannot-open",
    "permission", "io", "busy"); ``path`` is the database; the message says both in words."""

    def __init__(self, path: str, kind: str, message: str):
        self.path, self.kind = path, kind
        super().__init__(f"storage unavailable: {message} (database {path})")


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
    #: boltzmann.reference_key of params (its collision rule), computed once when the job was
    #: stored and read back since: what the search for its Boltzmann reference looks up
    reference_key: str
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
    counts: dict[str, int]        # jobs by state (every state of jobs.JOB_STATES)
    state: str                    # jobs.sweep_state of counts and cancelled
    progress: float               # jobs.sweep_progress
    identity: str                 # jobs.sweep_identity of spec and seed


@dataclass
class SweepCreated:
    sweep: SweepRecord
    new: int                      # jobs created
    reused: int                   # jobs reused (all of them when existing)
    job_ids: list[int]
    existing: bool = False        # the sweep was there already (the API answers 200, not 201)


@dataclass
class SweepCancelled(SweepRecord):
    """The sweep after ``Catalog.cancel_sweep``, and what the call did: ``changed`` False when
    the sweep had finished (its state done, failed or cancelled) and nothing changed; else it is
    now cancelled and ``jobs_cancelled`` of its jobs were (the others are finished or still held
    by another sweep)."""
    changed: bool = False
    jobs_cancelled: int = 0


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


@dataclass
class ServiceHealth:
    """What /health needs, read at one instant (``Catalog.health``)."""
    status: str                   # jobs.service_status: "ok" or "degraded"
    jobs: dict[str, int]          # jobs by state (every state of jobs.JOB_STATES)
    workers: list[WorkerRecord]   # the live workers, by id


__all__ = ["LeaseStatus", "StorageUnavailable", "JobRecord", "SweepRecord", "SweepCreated",
           "SweepCancelled", "Histogram", "Snapshot", "JobResult", "WorkerRecord",
           "ServiceHealth"]
