"""/sweeps: post a sweep (expanded into jobs; the same sweep posted again is returned with 200),
list, read and cancel sweeps, list their jobs, and export their curves in long format (JSON,
CSV or Parquet, with provenance: export.py)."""
from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query, Response

from .. import export
from ..binding import kernel_version
from ..models import (JobPage, ListQuery, SweepCancelOut, SweepCreatedOut, SweepCurvesOut,
                      SweepCurvesQuery, SweepId, SweepOut, SweepPage, SweepRequest)
from ..settings import Settings
from ..storage import Catalog
from .deps import Auth, SettingsDep, StorageDep, conflict, found
from .problems import SafeJSONResponse
from .views import job_out, page, sweep_cancel_out, sweep_out

router = APIRouter(prefix="/sweeps", tags=["sweeps"])
Listing = Annotated[ListQuery, Query()]
PARQUET = "application/vnd.apache.parquet"


@router.post("", status_code=201, response_model=SweepCreatedOut, dependencies=[Auth],
             responses={200: {"model": SweepCreatedOut,
                              "description": "the same sweep (same spec and seed) was posted "
                                             "before: it is returned, its jobs reused"}})
def create_sweep(req: SweepRequest, store: StorageDep, settings: SettingsDep,
                 response: Response):
    return stored_sweep(req, store, settings, response)


def stored_sweep(req: SweepRequest, store: Catalog, settings: Settings,
                 response: Response) -> dict[str, Any]:
    """Expand ``req`` into jobs and store it (Catalog.create_sweep): the body of a
    SweepCreatedOut, the status 200 instead of 201 when the same sweep was posted before."""
    specs = req.expand(settings, kernel_version())
    created = store.create_sweep(req.model_dump(mode="json"), req.seed, req.priority, specs,
                                 force=req.force)
    if created.existing:
        response.status_code = 200
    return {"sweep": sweep_out(created.sweep), "jobs_new": created.new,
            "jobs_reused": created.reused, "job_ids": created.job_ids,
            "existing": created.existing}


@router.get("", response_model=SweepPage)
def list_sweeps(q: Listing, store: StorageDep):
    return page(store.list_sweeps(state=q.state, limit=q.limit, offset=q.offset), sweep_out,
                q.limit, q.offset)


@router.get("/{sweep_id}", response_model=SweepOut)
def get_sweep(sweep_id: SweepId, store: StorageDep):
    return sweep_out(found(store.get_sweep(sweep_id), "sweep", sweep_id))


@router.post("/{sweep_id}/cancel", response_model=SweepCancelOut, dependencies=[Auth])
def cancel_sweep(sweep_id: SweepId, store: StorageDep):
    """Cancel the sweep's queued and running jobs (except those another sweep holds); a sweep
    that has finished changes nothing and says so (``changed`` false)."""
    return sweep_cancel_out(found(store.cancel_sweep(sweep_id), "sweep", sweep_id))


@router.get("/{sweep_id}/jobs", response_model=JobPage)
def sweep_jobs(sweep_id: SweepId, q: Listing, store: StorageDep):
    found(store.get_sweep(sweep_id), "sweep", sweep_id)
    return page(store.list_sweep_jobs(sweep_id, state=q.state, limit=q.limit, offset=q.offset),
                job_out, q.limit, q.offset)


@router.get("/{sweep_id}/curves", response_model=SweepCurvesOut,
            responses={200: {"content": {"text/csv": {}, PARQUET: {}}}})
def sweep_curves(sweep_id: SweepId, q: Annotated[SweepCurvesQuery, Query()], store: StorageDep):
    """The curves of the sweep's done jobs in long format, one row per (job, tau), with both
    theories and the deviation from ``theory`` (export.py says every column); the jobs not done
    are left out and listed in the provenance (``left_out``).  409 while no job is done.  The
    curves come in one read (Catalog.get_curves, in the order of the grid)."""
    sweep = found(store.get_sweep(sweep_id), "sweep", sweep_id)
    jobs, _ = store.list_sweep_jobs(sweep_id, limit=sweep.n_jobs)
    curves = store.get_curves([j.id for j in jobs if j.state == "done"])
    if not curves:
        raise conflict(f"sweep {sweep_id} has no done job yet (jobs by state: "
                       + ", ".join(f"{k} {v}" for k, v in sweep.counts.items() if v) + ")")
    table = export.curves_table(sweep, jobs, curves, q.theory, export.server_context())
    left_out = {"X-Roughgas-Jobs-Left-Out": str(len(jobs) - len(curves))}
    name = f"sweep-{sweep_id}-curves"
    if q.format == "parquet":
        return Response(export.parquet_bytes(table), media_type=PARQUET, headers={
            **left_out, "Content-Disposition": f'attachment; filename="{name}.parquet"'})
    if q.format == "csv":
        return Response(export.csv_text(table), media_type="text/csv", headers={
            **left_out, "Content-Disposition": f'attachment; filename="{name}.csv"'})
    return SafeJSONResponse({"sweep_id": sweep_id, "theory": q.theory,
                             **export.json_columns(table)}, headers=left_out)
