"""GET /health: the service, its kernel, its workers and its queue."""
from __future__ import annotations

from fastapi import APIRouter

from .. import __version__
from ..binding import kernel_build, kernel_version
from ..models import HealthOut
from .deps import SettingsDep, StorageDep

router = APIRouter(tags=["service"])


@router.get("/health", response_model=HealthOut)
def health(store: StorageDep, settings: SettingsDep):
    workers = store.workers_alive(3 * settings.heartbeat_s + 2.0)
    depth = store.queue_depth()
    return {"status": "ok", "version": __version__, "kernel_version": kernel_version(),
            "kernel_build": kernel_build(), "schema_version": getattr(store, "schema_version", 0),
            "workers_alive": len(workers),
            "workers": [{"id": w.id, "pid": w.pid, "host": w.host, "last_seen": w.last_seen,
                         "job_id": w.job_id} for w in workers],
            "queue_depth": depth.get("queued", 0), "jobs": depth}
