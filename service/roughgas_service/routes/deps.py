"""What every route may ask for: the catalogue and the settings of the app (``StorageDep``,
``SettingsDep``), the bearer token of a mutating request (``Auth``), a slot for an expensive
computation (``SlotsDep``), and the answers for a record that is not there (``found``: 404) or
not in the state an answer needs (``conflict``, ``require_done``: 409).

The errors a route can answer follow from these: problems.document_errors reads them off each
route (its dependencies, and the helpers its function calls: a 409 raised as ``conflict`` is
documented, one raised as a bare HTTPException is not) into the OpenAPI document, and
gate.RequestGate checks the token of a route that depends on ``require_token`` before its body
is read.
"""
from __future__ import annotations

import hmac
import threading
from contextlib import contextmanager
from typing import Annotated, Any, Iterator, TypeVar

from fastapi import Depends, HTTPException, Request

from ..errors import InputError, Overloaded
from ..settings import Settings
from ..storage import Catalog, JobRecord

Record = TypeVar("Record")


def app_settings(request: Request) -> Settings:
    return request.app.state.settings


def app_storage(request: Request) -> Catalog:
    return request.app.state.storage


SettingsDep = Annotated[Settings, Depends(app_settings)]
StorageDep = Annotated[Catalog, Depends(app_storage)]


# ------------------------------------------------------------------------- the token
def token_problem(settings: Settings, authorization: str | None) -> dict[str, Any] | None:
    """The 401 problem of a request whose ``Authorization`` header is not ``Bearer
    <ROUGHGAS_API_TOKEN>`` (None when it is, or when no token is configured)."""
    token = settings.api_token
    if not token:
        return None
    scheme, _, given = (authorization or "").partition(" ")
    if scheme.lower() == "bearer" and hmac.compare_digest(given.strip().encode(), token.encode()):
        return None
    return InputError("authorization", "a valid 'Authorization: Bearer <token>' header is "
                      "required (ROUGHGAS_API_TOKEN is set)", "Bearer <token>",
                      status=401).problem()


#: the headers of a 401
CHALLENGE = {"WWW-Authenticate": "Bearer"}


def require_token(request: Request, settings: SettingsDep) -> None:
    """401 unless the request carries ``Authorization: Bearer <ROUGHGAS_API_TOKEN>`` (when a
    token is configured).  The gate checks it first, before the body is read; this dependency
    marks the route as guarded (and checks again)."""
    problem = token_problem(settings, request.headers.get("authorization"))
    if problem is not None:
        raise HTTPException(401, detail=[problem], headers=CHALLENGE)


#: the dependency of every mutating route
Auth = Depends(require_token)


# ------------------------------------------------------------------------- expensive reads
class Slots:
    """At most ``limit`` expensive computations at once (a semaphore that never waits): a
    computation beyond the limit is ``Overloaded`` at once (503 with Retry-After)."""

    def __init__(self, limit: int, setting: str):
        self.limit, self.setting = limit, setting
        self._free = threading.BoundedSemaphore(limit)

    @contextmanager
    def taken(self, what: str) -> Iterator[None]:
        if not self._free.acquire(blocking=False):
            raise Overloaded(what, self.limit, self.setting)
        try:
            yield
        finally:
            self._free.release()


def expensive_slots(request: Request) -> Slots:
    """The app's slots for expensive reads (ROUGHGAS_MAX_EXPENSIVE_REQUESTS)."""
    return request.app.state.expensive_slots


SlotsDep = Annotated[Slots, Depends(expensive_slots)]


# ------------------------------------------------------------------------- records
def found(record: Record | None, kind: str, record_id: int) -> Record:
    """The record storage returned, or a 404 problem naming ``{kind}_id``."""
    if record is None:
        raise InputError(f"{kind}_id", f"{kind} {record_id} not found", status=404)
    return record


def conflict(detail: str) -> HTTPException:
    """The 409 of a record not in the state an answer needs (``raise conflict(...)``); its
    detail is one sentence."""
    return HTTPException(409, detail=detail)


def require_done(job: JobRecord, what: str, stored: bool = True) -> None:
    """409 unless ``job`` is done and its ``what`` ("curve is", "histograms are") ``stored``."""
    if job.state != "done" or not stored:
        raise conflict(f"job {job.id} is {job.state}: its {what} stored when it is done")
