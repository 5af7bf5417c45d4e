"""The HTTP API's routes, one APIRouter per resource; ``api.create_app`` includes ``ROUTERS``.

Every route is a plain ``def`` (run in the threadpool: SQLite and the theory are blocking) and
gets the storage and the settings through ``deps.StorageDep`` and ``deps.SettingsDep``; errors
are raised (``InputError``, 409 ``HTTPException``) and turned into bodies by ``problems``.
"""
from __future__ import annotations

from . import health, jobs, sweeps, theory

ROUTERS = (health.router, sweeps.router, jobs.router, theory.router)

__all__ = ["ROUTERS"]
