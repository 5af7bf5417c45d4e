"""GET /health: the service, its kernel, its workers, its queue and its executor; "degraded" when
jobs wait (queued or running) and nothing can run them: no worker alive (Catalog.health, read at
one instant), or the Dask executor's scheduler unreachable (executors/status.py)."""
from __future__ import annotations

from fastapi import APIRouter

from .. import __version__
from ..binding import kernel_build, kernel_version
from ..executors.status import executor_health
from ..jobs import service_status
from ..models import HealthOut
from .deps import SettingsDep, StorageDep

router = APIRouter(tags=["service"])


@router.get("/health", response_model=HealthOut)
def health(store: StorageDep, settings: SettingsDep):
    now = store.health(3 * settings.heartbeat_s + 2.0)
    executor = executor_health(settings)
    status = now.status
    if executor["kind"] == "dask" and not executor["scheduler_reachable"]:
        status = service_status(now.jobs, 0)  # the dispatcher is alive, but no Dask worker is
    return {"status": status, "version": __version__, "kernel_version": kernel_version(),
            "kernel_build": kernel_build(), "schema_version": getattr(store, "schema_version", 0),
            "workers_alive": len(now.workers),
            "workers": [{"id": w.id, "pid": w.pid, "host": w.host, "last_seen": w.last_seen,
                         "job_id": w.job_id} for w in now.workers],
            "queue_depth": now.jobs.get("queued", 0), "jobs": now.jobs, "auth": settings.auth,
            "executor": executor}
