"""The HTTP API's routes, one APIRouter per resource; ``api.create_app`` includes ``ROUTERS``.

Every route is a plain ``def`` (run in the threadpool: SQLite and the theory are blocking) and
gets the storage and the settings through ``deps.StorageDep`` and ``deps.SettingsDep``; errors
are raised (``InputError``, 409 ``HTTPException``) and turned into bodies by ``problems``.
What a route can answer is read off the route (``problems.errors_of``) for the OpenAPI document,
and its token, body size and JSON are checked before it by ``gate.RequestGate``: a route added
to one of ROUTERS gets both without declaring anything.
"""
from __future__ import annotations

from fastapi.routing import APIRoute

from . import docs, health, jobs, sweeps, theory

ROUTERS = (health.router, sweeps.router, jobs.router, theory.router, docs.router)


def api_routes() -> tuple[APIRoute, ...]:
    """Every route of ROUTERS, in the order the app matches them (their paths include their
    router's prefix)."""
    return tuple(r for router in ROUTERS for r in router.routes if isinstance(r, APIRoute))


__all__ = ["ROUTERS", "api_routes"]
