"""What every route may ask for: the catalogue and the settings of the app (``StorageDep``,
``SettingsDep``), the bearer token of a mutating request (``Auth``), and the two answers for a
record that is not there (``found``: 404) or not finished (``require_done``: 409)."""
from __future__ import annotations

import hmac
from typing import Annotated, TypeVar

from fastapi import Depends, HTTPException, Request

from ..errors import InputError
from ..settings import Settings
from ..storage import Catalog, JobRecord

Record = TypeVar("Record")


def app_settings(request: Request) -> Settings:
    return request.app.state.settings


def app_storage(request: Request) -> Catalog:
    return request.app.state.storage


SettingsDep = Annotated[Settings, Depends(app_settings)]
StorageDep = Annotated[Catalog, Depends(app_storage)]


def require_token(request: Request, settings: SettingsDep) -> None:
    """401 unless the request carries ``Authorization: Bearer <ROUGHGAS_API_TOKEN>`` (when a
    token is configured)."""
    token = settings.api_token
    if not token:
        return
    scheme, _, given = request.headers.get("authorization", "").partition(" ")
    if scheme.lower() != "bearer" or not hmac.compare_digest(given.strip().encode(),
                                                             token.encode()):
        problem = InputError("authorization", "a valid 'Authorization: Bearer <token>' header "
                             "is required (ROUGHGAS_API_TOKEN is set)", "Bearer <token>",
                             status=401).problem()
        raise HTTPException(401, detail=[problem], headers={"WWW-Authenticate": "Bearer"})


#: the dependency of every mutating route
Auth = Depends(require_token)


def found(record: Record | None, kind: str, record_id: int) -> Record:
    """The record storage returned, or a 404 problem naming ``{kind}_id``."""
    if record is None:
        raise InputError(f"{kind}_id", f"{kind} {record_id} not found", status=404)
    return record


def require_done(job: JobRecord, what: str, stored: bool = True) -> None:
    """409 unless ``job`` is done and its ``what`` ("curve is", "histograms are") ``stored``."""
    if job.state != "done" or not stored:
        raise HTTPException(409, detail=f"job {job.id} is {job.state}: its {what} stored when "
                                        "it is done")
