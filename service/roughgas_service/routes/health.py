"""GET /health: the service, its kernel, its workers and its queue; "degraded" when jobs wait
(queued or running) and no worker is alive (Catalog.health, read at one instant)."""
from __future__ import annotations

from fastapi import APIRouter

from .. import __version__
from ..binding import kernel_build, kernel_version
from ..models import HealthOut
from .deps import SettingsDep, StorageDep

router = APIRouter(tags=["service"])


@router.get("/health", response_model=HealthOut)
def health(store: StorageDep, settings: SettingsDep):
    now = store.health(3 * settings.heartbeat_s + 2.0)
    return {"status": now.status, "version": __version__, "kernel_version": kernel_version(),
            "kernel_build": kernel_build(), "schema_version": getattr(store, "schema_version", 0),
            "workers_alive": len(now.workers),
            "workers": [{"id": w.id, "pid": w.pid, "host": w.host, "last_seen": w.last_seen,
                         "job_id": w.job_id} for w in now.workers],
            "queue_depth": now.jobs.get("queued", 0), "jobs": now.jobs, "auth": settings.auth}
