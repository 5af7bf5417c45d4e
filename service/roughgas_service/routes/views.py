"""Storage records as response bodies (the shapes of models.JobOut, SweepOut, SweepCancelOut
and the pages)."""
from __future__ import annotations

from typing import Any, Callable

from ..jobs import job_progress
from ..storage import JobRecord, SweepCancelled, SweepRecord


def job_out(job: JobRecord) -> dict[str, Any]:
    return {"id": job.id, "identity": job.identity, "state": job.state, "params": job.params,
            "seed": job.seed, "kernel_version": job.kernel_version, "attempts": job.attempts,
            "priority": job.priority,
            "progress": {"tau": job.progress_tau, "collisions": job.progress_collisions,
                         "fraction": job_progress(job.state, job.progress_tau,
                                                  job.params.get("tau_max"))},
            "error": job.error, "summary": job.summary, "created_at": job.created_at,
            "started_at": job.started_at, "finished_at": job.finished_at,
            "sweep_ids": job.sweep_ids}


def sweep_out(s: SweepRecord) -> dict[str, Any]:
    return {"id": s.id, "label": s.spec.get("label"), "state": s.state, "n_jobs": s.n_jobs,
            "counts": s.counts, "progress": s.progress, "seed": s.seed, "priority": s.priority,
            "cancelled": s.cancelled, "created_at": s.created_at, "spec": s.spec}


def page(found: tuple[list[Any], int], convert: Callable[[Any], dict[str, Any]], limit: int,
         offset: int) -> dict[str, Any]:
    """A page of a listing: (records, total) from storage, each record converted."""
    items, total = found
    return {"items": [convert(r) for r in items], "total": total, "limit": limit,
            "offset": offset}


def sweep_cancel_out(c: SweepCancelled) -> dict[str, Any]:
    """The answer to a cancellation: the sweep, whether anything changed, and in words."""
    if c.changed:
        message = (f"sweep {c.id} cancelled: {c.jobs_cancelled} of its jobs cancelled (the "
                   "others had finished or are held by another sweep)")
    else:
        message = f"sweep {c.id} had finished ({c.state}): nothing changed"
    return {**sweep_out(c), "changed": c.changed, "jobs_cancelled": c.jobs_cancelled,
            "message": message}
