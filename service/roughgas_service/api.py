"""The HTTP API (FastAPI): ``create_app(settings, storage)`` wires the routes (routes/, one
APIRouter per resource), the error handlers and the errors of the OpenAPI document
(routes/problems.py) and the checks before any route (routes/gate.py: token, body size, JSON);
it holds no route of its own.  The module-level ``app`` (for ``uvicorn roughgas_service.api:app``)
is built on first access from ``get_settings()``.  ``roughgas-server`` (server.py) runs it under
uvicorn next to its worker processes; no kernel runs in this process (the binding is imported
only to check parameters and read the kernel version).

Conventions: invalid input gives 422 and an unknown id 404, both with ``detail`` a list of
``{field, loc, msg, type, allowed}``; a result of an unfinished job 409; a request body over
ROUGHGAS_MAX_REQUEST_BYTES 413; with ROUGHGAS_API_TOKEN set every POST needs ``Authorization:
Bearer <token>`` (401 otherwise, whatever the body); an unusable storage (disk full, read-only)
or an expensive read beyond ROUGHGAS_MAX_EXPENSIVE_REQUESTS 503 with Retry-After.  The OpenAPI
document lists each operation's codes with their bodies.  Non-finite floats never break a
response: +-inf is written as "inf"/"-inf" and NaN as null (mu = inf as "inf").
"""
from __future__ import annotations

import logging

from fastapi import FastAPI

from . import __version__
from .routes import ROUTERS, api_routes
from .routes.deps import Slots
from .routes.gate import RequestGate
from .routes.problems import HANDLERS, SafeJSONResponse, document_errors
from .settings import Settings, get_settings
from .storage import Catalog, SQLiteStorage
from .ui import router as ui_router


def create_app(settings: Settings | None = None, storage: Catalog | None = None) -> FastAPI:
    """The app over ``storage`` (default: SQLite at ``settings.db``; StorageUnavailable if it
    cannot be opened) with ``settings`` (default: get_settings()); routes read both from
    ``app.state`` (routes.deps).  An API open to mutations is a warning in the log."""
    settings = settings or get_settings()
    warning = settings.auth_warning()
    if warning:
        logging.getLogger("roughgas.api").warning(warning)
    app = FastAPI(title="roughgas", version=__version__,
                  description="Sweeps of the rough-sphere cooling kernel, with the HCS theory "
                              "beside every result.",
                  default_response_class=SafeJSONResponse,
                  docs_url=None, redoc_url=None)  # served by routes/docs.py, without a CDN
    app.state.settings = settings
    app.state.storage = storage or SQLiteStorage.from_settings(settings)
    app.state.expensive_slots = Slots(settings.max_expensive_requests, "MAX_EXPENSIVE_REQUESTS")
    app.add_middleware(RequestGate, limit=settings.max_request_bytes, routes=api_routes())
    for error, handler in HANDLERS.items():
        app.add_exception_handler(error, handler)
    for router in (*ROUTERS, ui_router):  # the JSON API, then the dashboard under /ui/
        app.include_router(router)
    document_errors(app, api_routes())
    return app


_app: FastAPI | None = None


def __getattr__(name: str):
    """``roughgas_service.api:app`` is built on first access from get_settings()."""
    global _app
    if name == "app":
        if _app is None:
            _app = create_app()
        return _app
    raise AttributeError(name)


__all__ = ["create_app", "SafeJSONResponse"]
