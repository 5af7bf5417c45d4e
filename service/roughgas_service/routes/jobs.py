"""/jobs: the search across the store (filters on every job parameter, state, sweep and kernel
version; sorted, paged); /jobs/{id}: a job, its cancellation, and its results: the curve with
both theories beside it (JSON or CSV), the histograms and the snapshots.  The theories are the
ones the worker stored with the curve (analysis.stored_theory), never recomputed here."""
from __future__ import annotations

import csv
import io
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Query
from fastapi.responses import Response

from .. import analysis
from ..models import (CurveOut, HistogramsOut, JobCurveQuery, JobId, JobOut, JobPage, JobQuery,
                      SnapshotsOut)
from .deps import Auth, StorageDep, found, require_done
from .views import job_out, page

router = APIRouter(prefix="/jobs", tags=["jobs"])
#: the simulation's columns of a curve (after tau)
SIMULATION_FIELDS = analysis.CURVE_FIELDS[1:]


@router.get("", response_model=JobPage)
def find_jobs(q: Annotated[JobQuery, Query()], store: StorageDep):
    """The jobs meeting every filter given: ``<parameter>`` (any of the values given, compared
    as job identity compares them: eps=1 finds 1.0, mu=inf), ``<parameter>_min`` and
    ``<parameter>_max`` for numbers (mu = inf above every number), ``state``, ``sweep``,
    ``kernel_version``; sorted by ``sort``, one page of ``limit`` from ``offset``.  A query
    parameter that is none of these is refused (422 naming it)."""
    filters, sort = q.search()
    return page(store.find_jobs(filters, sort, limit=q.limit, offset=q.offset), job_out,
                q.limit, q.offset)


@router.get("/{job_id}", response_model=JobOut)
def get_job(job_id: JobId, store: StorageDep):
    return job_out(found(store.get_job(job_id), "job", job_id))


@router.post("/{job_id}/cancel", response_model=JobOut, dependencies=[Auth])
def cancel_job(job_id: JobId, store: StorageDep):
    return job_out(found(store.cancel_job(job_id), "job", job_id))


def curve_csv(job_id: int, curve: dict[str, np.ndarray], theory: dict[str, dict]) -> Response:
    """The curve as CSV: tau, the simulation's columns, then T_<theory> and R_<theory> (empty
    where a theory has no curve)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    th_cols = [(n, k) for n in analysis.THEORIES for k in ("T", "R")]
    w.writerow(["tau", *SIMULATION_FIELDS, *(f"{k}_{n}" for n, k in th_cols)])
    for i in range(curve["tau"].size):
        row = [repr(float(curve[c][i])) for c in analysis.CURVE_FIELDS]
        row += [repr(float(theory[n][k][i])) if k in theory[n] else "" for n, k in th_cols]
        w.writerow(row)
    return Response(buf.getvalue(), media_type="text/csv",
                    headers={"Content-Disposition":
                             f'attachment; filename="job-{job_id}-curve.csv"'})


def _listed(entry: dict[str, Any]) -> dict[str, Any]:
    return {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in entry.items()}


@router.get("/{job_id}/curve", response_model=CurveOut,
            responses={200: {"content": {"text/csv": {}}}})
def job_curve(job_id: JobId, q: Annotated[JobCurveQuery, Query()], store: StorageDep):
    job = found(store.get_job(job_id), "job", job_id)
    require_done(job, "curve is")
    curve = store.get_curve(job.id)
    require_done(job, "curve is", stored=curve is not None)
    theory = analysis.stored_theory(curve, job.summary)
    if q.format == "csv":
        return curve_csv(job.id, curve, theory)
    return {"job_id": job.id, "tau": curve["tau"].tolist(),
            "simulation": {k: curve[k].tolist() for k in SIMULATION_FIELDS},
            "theory": {name: _listed(entry) for name, entry in theory.items()}}


@router.get("/{job_id}/histograms", response_model=HistogramsOut)
def job_histograms(job_id: JobId, store: StorageDep):
    job = found(store.get_job(job_id), "job", job_id)
    require_done(job, "histograms are")
    return {"job_id": job.id, "histograms": [
        {"tau": h.tau, "quantity": h.quantity, "edges": h.edges.tolist(),
         "counts": h.counts.tolist(), "excluded": h.excluded}
        for h in store.get_histograms(job.id)]}


@router.get("/{job_id}/snapshots", response_model=SnapshotsOut)
def job_snapshots(job_id: JobId, store: StorageDep):
    job = found(store.get_job(job_id), "job", job_id)
    require_done(job, "snapshots are")
    return {"job_id": job.id, "snapshots": [
        {"tau": s.tau, "v": s.v.tolist(), "w": s.w.tolist()}
        for s in store.get_snapshots(job.id)]}
