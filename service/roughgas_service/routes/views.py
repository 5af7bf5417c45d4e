"""Storage records as response bodies (the shapes of models.JobOut, SweepOut and the pages)."""
from __future__ import annotations

import math
from typing import Any, Callable

from ..storage import JobRecord, SweepRecord


def _progress_fraction(job: JobRecord) -> float:
    if job.state == "done":
        return 1.0
    if job.state != "running":
        return 0.0
    tau_max = float(job.params.get("tau_max", 1.0))
    return min(1.0, math.log1p(max(job.progress_tau, 0.0)) / math.log1p(tau_max))


def job_out(job: JobRecord) -> dict[str, Any]:
    return {"id": job.id, "identity": job.identity, "state": job.state, "params": job.params,
            "seed": job.seed, "kernel_version": job.kernel_version, "attempts": job.attempts,
            "priority": job.priority,
            "progress": {"tau": job.progress_tau, "collisions": job.progress_collisions,
                         "fraction": _progress_fraction(job)},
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
