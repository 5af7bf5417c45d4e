"""``JobQueue``: what a worker or an executor needs of storage, and nothing else.

The job lifecycle (DESIGN.md) as seen by whoever runs jobs.  ``claim`` takes the
highest-priority, oldest queued job atomically and gives it a lease; ``renew`` extends the lease
between chunks, stores the progress and tells of a cancellation; ``complete`` stores all results
and the summary at once; ``fail`` requeues (retryable errors) or fails the job; ``release`` hands
a job back unchanged on a graceful stop.  ``requeue_expired`` puts a running job whose lease has
expired back in the queue with attempts + 1, or fails it once attempts reaches the backend's
maximum (MAX_ATTEMPTS by default) with the last error.  Only the lease owner's renew, complete,
fail and release count; ``release_owned`` hands all of one owner's jobs back at once.
``heartbeat`` and ``remove_worker`` keep the list of live workers that
/health shows (a backend forgets workers unseen for long); ``changed`` is a cheap hint that
something may be new, so an idle worker claims only then.

Every method may raise ``StorageUnavailable`` (records.py) and then changed nothing.

A backend may implement this interface alone: jobs are created through ``Catalog.create_sweep``
of the backend that owns them, and a JobQueue only consumes them (a Dask executor's task side,
for instance, hands claim/renew/complete on to its dispatcher).
"""
from __future__ import annotations

from typing import Protocol, runtime_checkable

from .records import JobRecord, JobResult, LeaseStatus

#: attempts of a job before a retryable error or an expired lease fails it
MAX_ATTEMPTS = 3


@runtime_checkable
class JobQueue(Protocol):
    """Claim, lease and finish jobs; announce the worker."""

    def claim(self, worker_id: str, lease_s: float,
              kernel_version: str | None = None) -> JobRecord | None:
        """The next queued job (highest priority, then oldest), now running for worker_id with
        a lease of lease_s seconds; only jobs of kernel_version when given; None if there is
        none.  Expired leases are requeued first."""

    def renew(self, job_id: int, worker_id: str, lease_s: float, progress_tau: float,
              progress_collisions: int) -> LeaseStatus:
        """Extend the lease by lease_s from now and store the progress (tau reached,
        collisions)."""

    def complete(self, job_id: int, worker_id: str, result: JobResult) -> bool:
        """Store the results and mark the job done, all or nothing; False (nothing stored) if
        worker_id no longer holds the job."""

    def fail(self, job_id: int, worker_id: str, error: str, retry: bool = False) -> str | None:
        """Record an error: requeue with attempts + 1 (retry, while attempts stays below the
        maximum) or fail the job.  The new state, or None if worker_id no longer holds it."""

    def release(self, job_id: int, worker_id: str) -> bool:
        """Hand a running job back to the queue unchanged (attempts and all)."""

    def release_owned(self, worker_id: str) -> list[int]:
        """Hand every running job of worker_id back to the queue unchanged, as ``release``
        does one (an executor that restarts under a stable id takes back at once what its
        previous run held); their ids."""

    def requeue_expired(self, now: float | None = None) -> int:
        """Requeue (or fail, at the last attempt) every running job whose lease expired before
        now (default: the current time); the number of jobs affected."""

    def changed(self) -> bool:
        """Whether anyone else may have changed the queue since this thread last asked (True
        the first time; a True may be spurious, a False is not)."""

    def heartbeat(self, worker_id: str, job_id: int | None = None) -> None:
        """Announce worker_id alive, running job_id (None: idle)."""

    def remove_worker(self, worker_id: str) -> None:
        """Forget worker_id (it stops)."""

    def close(self) -> None:
        """Release the backend's resources (connections)."""


__all__ = ["JobQueue", "MAX_ATTEMPTS"]
