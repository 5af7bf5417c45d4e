"""/sweeps: post a sweep (expanded into jobs), list, read and cancel sweeps, list their jobs."""
from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query

from ..binding import kernel_version
from ..models import (JobPage, ListQuery, SweepCreatedOut, SweepId, SweepOut, SweepPage,
                      SweepRequest)
from .deps import Auth, SettingsDep, StorageDep, found
from .views import job_out, page, sweep_out

router = APIRouter(prefix="/sweeps", tags=["sweeps"])
Listing = Annotated[ListQuery, Query()]


@router.post("", status_code=201, response_model=SweepCreatedOut, dependencies=[Auth])
def create_sweep(req: SweepRequest, store: StorageDep, settings: SettingsDep):
    specs = req.expand(settings, kernel_version())
    created = store.create_sweep(req.model_dump(mode="json"), req.seed, req.priority, specs,
                                 force=req.force)
    return {"sweep": sweep_out(created.sweep), "jobs_new": created.new,
            "jobs_reused": created.reused, "job_ids": created.job_ids}


@router.get("", response_model=SweepPage)
def list_sweeps(q: Listing, store: StorageDep):
    return page(store.list_sweeps(state=q.state, limit=q.limit, offset=q.offset), sweep_out,
                q.limit, q.offset)


@router.get("/{sweep_id}", response_model=SweepOut)
def get_sweep(sweep_id: SweepId, store: StorageDep):
    return sweep_out(found(store.get_sweep(sweep_id), "sweep", sweep_id))


@router.post("/{sweep_id}/cancel", response_model=SweepOut, dependencies=[Auth])
def cancel_sweep(sweep_id: SweepId, store: StorageDep):
    return sweep_out(found(store.cancel_sweep(sweep_id), "sweep", sweep_id))


@router.get("/{sweep_id}/jobs", response_model=JobPage)
def sweep_jobs(sweep_id: SweepId, q: Listing, store: StorageDep):
    found(store.get_sweep(sweep_id), "sweep", sweep_id)
    return page(store.list_sweep_jobs(sweep_id, state=q.state, limit=q.limit, offset=q.offset),
                job_out, q.limit, q.offset)
