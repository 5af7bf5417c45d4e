"""/jobs: the search across the store (filters on every job parameter, state, sweep and kernel
version; sorted, paged); /jobs/{id}: a job, its cancellation, and its results: the curve with
both theories beside it (JSON or CSV), the histograms and the snapshots.  The theories are the
ones the worker stored with the curve (analysis.stored_theory), never recomputed here.

The curve of an event-driven job carries its Boltzmann-level reference when done DSMC jobs of
its collision rule exist (``boltzmann``: their mean on the job's grid and the split of the
deviation from theory, boltzmann.py), computed when read, since a DSMC job may finish after
the job, unless asked without it (``boltzmann=false``); ``POST /jobs/{id}/boltzmann`` queues
such a reference as a sweep of its own."""
from __future__ import annotations

import csv
import io
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Body, Query
from fastapi.responses import Response

from .. import analysis, boltzmann
from ..models import (BoltzmannRequest, CurveOut, HistogramsOut, JobCurveQuery, JobId, JobOut,
                      JobPage, JobQuery, SnapshotsOut, SweepCreatedOut)
from .deps import Auth, SettingsDep, StorageDep, conflict, found, require_done
from .sweeps import stored_sweep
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


def _listed_or_none(entry: dict[str, Any] | None) -> dict[str, Any] | None:
    return None if entry is None else _listed(entry)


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
            "theory": {name: _listed(entry) for name, entry in theory.items()},
            "boltzmann": _listed_or_none(boltzmann.reference_block(store, job, curve, theory)
                                         if q.boltzmann else None)}


@router.post("/{job_id}/boltzmann", status_code=201, response_model=SweepCreatedOut,
             dependencies=[Auth], responses={200: {
                 "model": SweepCreatedOut, "description": "the same reference was requested "
                 "before: its sweep is returned, its jobs reused"}})
def request_boltzmann(job_id: JobId, store: StorageDep, settings: SettingsDep,
                      response: Response,
                      req: Annotated[BoltzmannRequest | None, Body()] = None):
    """Queue the Boltzmann-level reference of an event-driven job: a sweep (label "Boltzmann
    (DSMC) reference of job <id>") of DSMC jobs with the job's parameters but method "dsmc",
    ``n_particles`` (default the job's own, up to ROUGHGAS_MAX_N_PARTICLES_DSMC) and
    ``replicas`` (default 1).  Once one of them is done, the job's curve carries it
    (``boltzmann``).  Requested again, the same sweep is returned (200).  409 for a DSMC job:
    it is a reference itself."""
    job = found(store.get_job(job_id), "job", job_id)
    if boltzmann.is_dsmc(job.params):
        raise conflict(f"job {job.id} is itself a DSMC job (method dsmc): it is a "
                       "Boltzmann-level reference, not an event-driven job that needs one")
    sweep = (req or BoltzmannRequest()).sweep(job.id, job.params, job.priority)
    return stored_sweep(sweep, store, settings, response)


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
