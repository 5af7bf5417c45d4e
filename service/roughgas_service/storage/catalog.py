"""``Catalog``: what the API and the reports need of storage: sweeps, jobs, results, workers and
the schema version.

``create_sweep`` belongs here, not to the JobQueue: posting a sweep is the API's act, and its core
is a lookup in the catalogue (a job whose identity is already queued, running or done is reused,
so a rerun costs nothing); a queue only consumes the jobs it is given.  So a backend that merely
runs jobs (a Dask executor) implements JobQueue alone and never deduplicates.

Dedup rule: a sweep reuses the newest job with the same identity (jobs.job_identity) that is
queued, running or done, raising its priority to the sweep's if higher; failed and cancelled jobs
are not reused, and ``force`` always creates new jobs.

Sweep rule: a post whose sweep identity (jobs.sweep_identity: the spec without force and
priority, and the seed) equals that of a sweep not cancelled, and whose jobs would all be reused
and be exactly that sweep's jobs in order, gets that sweep back (``SweepCreated.existing``)
instead of a new one; a post with another priority gives the sweep that priority (each of its
unfinished jobs takes the highest priority of the sweeps, not cancelled, holding it).  A sweep
with a failed or cancelled job, or cancelled itself, is not returned: posting it again makes a
new sweep that reruns what failed.  ``force`` always makes a new sweep.

Listings return ``(records, total)``: one page (``limit``, ``offset``) and the number of all
records that match.  Every method may raise ``StorageUnavailable`` (records.py) and then changed
nothing.
"""
from __future__ import annotations

from typing import Any, Protocol, Sequence, runtime_checkable

import numpy as np

from ..jobs import JobFilters, JobSort, JobSpec
from .records import (Histogram, JobRecord, ServiceHealth, Snapshot, SweepCancelled, SweepCreated,
                      SweepRecord, WorkerRecord)


@runtime_checkable
class Catalog(Protocol):
    """Sweeps, jobs and their results, the live workers, the schema version."""

    # -- sweeps ---------------------------------------------------------------------------
    def create_sweep(self, spec: dict[str, Any], seed: int, priority: int,
                     jobs: Sequence[JobSpec], force: bool = False) -> SweepCreated:
        """Store a sweep (spec: the request as posted) and its jobs, in order, reusing jobs by
        identity unless force, or return the same sweep posted before (the module
        docstring)."""

    def get_sweep(self, sweep_id: int) -> SweepRecord | None:
        """The sweep with its counts, state and progress; None if there is no such sweep."""

    def list_sweeps(self, state: str | None = None, limit: int = 50,
                    offset: int = 0) -> tuple[list[SweepRecord], int]:
        """Sweeps in order of creation, only those in ``state`` when given."""

    def cancel_sweep(self, sweep_id: int) -> SweepCancelled | None:
        """Mark the sweep cancelled and cancel its queued and running jobs, except those that
        another sweep, not cancelled, also holds; a finished sweep (done, failed or cancelled)
        changes nothing (``changed`` False); None if there is no such sweep."""

    def list_sweep_jobs(self, sweep_id: int, state: str | None = None, limit: int = 50,
                        offset: int = 0) -> tuple[list[JobRecord], int]:
        """A sweep's jobs in the order of its grid, only those in ``state`` when given."""

    # -- jobs -----------------------------------------------------------------------------
    def find_jobs(self, filters: JobFilters | None = None, sort: JobSort | None = None,
                  limit: int = 50, offset: int = 0) -> tuple[list[JobRecord], int]:
        """The jobs meeting every filter (jobs.JobFilters: parameters with their defaults,
        states, sweep, kernel versions; all jobs when None), in the order of sort (by id when
        None), each with the ids of the sweeps holding it."""

    def get_job(self, job_id: int) -> JobRecord | None:
        """The job with the ids of the sweeps holding it; None if there is no such job."""

    def cancel_job(self, job_id: int) -> JobRecord | None:
        """Cancel a queued or running job (a running one stops at its worker's next renew); a
        finished job is returned unchanged; None if there is no such job."""

    # -- results (empty or None until the job is done) --------------------------------------
    def get_curve(self, job_id: int) -> dict[str, np.ndarray] | None:
        """The job's curves by name (tau, T, R, ..., theory.paper.T, ...)."""

    def get_curves(self, job_ids: Sequence[int], names: Sequence[str] | None = None
                   ) -> dict[int, dict[str, np.ndarray]]:
        """The curves of several jobs at once (one read, however many: a backend with a limit
        on a query's size splits it), only the columns ``names`` when given: job id -> its
        curves, for the jobs of ``job_ids`` that have any, in the order of ``job_ids``."""

    def get_histograms(self, job_id: int) -> list[Histogram]:
        """The job's histograms in the order they were recorded."""

    def get_snapshots(self, job_id: int) -> list[Snapshot]:
        """The job's snapshots in order of tau."""

    # -- health ---------------------------------------------------------------------------
    def workers_alive(self, within_s: float) -> list[WorkerRecord]:
        """Workers seen in the last within_s seconds, by id."""

    def queue_depth(self) -> dict[str, int]:
        """The number of jobs in each state (every state of jobs.JOB_STATES)."""

    def health(self, within_s: float) -> ServiceHealth:
        """The jobs by state and the workers seen in the last within_s seconds, read at one
        instant, with jobs.service_status of the two ("degraded" when jobs wait and no worker
        is alive)."""

    @property
    def schema_version(self) -> int:
        """The version of the stored schema."""

    def close(self) -> None:
        """Release the backend's resources (connections)."""


__all__ = ["Catalog"]
