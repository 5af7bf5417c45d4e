"""Configuration of the service: pydantic-settings, every field from a ``ROUGHGAS_`` variable.

``get_settings()`` is cached (functools.lru_cache); ``roughgas-server`` flags (--db, --host,
--port, --workers, --lease-s) override the environment by being written into it before the first
call, so the server, its uvicorn app and the worker processes it starts all see one
configuration.  Tests call ``get_settings.cache_clear()`` after changing the environment.

Authentication: with ROUGHGAS_API_TOKEN unset, or set to an empty (or blank) string, no token is
needed (``auth`` is "none"); since an empty variable may be a mistake (a template's
``${ROUGHGAS_API_TOKEN:-}``), ``auth_warning`` says so, and the app logs it as a warning at start.
"""
from __future__ import annotations

import os
from functools import lru_cache
from typing import Literal

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="ROUGHGAS_", extra="ignore",
                                      validate_default=True)

    db: str = Field("./data/roughgas.db", description="SQLite database file")
    host: str = Field("127.0.0.1", description="address the API binds")
    port: int = Field(8000, ge=0, le=65535, description="port of the API")
    workers: int = Field(default_factory=lambda: os.cpu_count() or 1, ge=0, le=1024,
                         description="worker processes roughgas-server supervises")
    lease_s: float = Field(30.0, gt=0.0, le=86400.0,
                           description="job lease in seconds; renewed between chunks")
    api_token: str | None = Field(None, description="bearer token required by every "
                                  "mutating endpoint when set (blanks around it are ignored; "
                                  "empty: no token, with a warning)")
    # caps
    max_jobs_per_sweep: int = Field(10_000, ge=1, le=10_000_000,
                                    description="cap on the jobs one sweep expands into")
    max_n_particles: int = Field(2_000_000, ge=2, le=268_435_456,
                                 description="cap on n_particles of an event-driven (edmd) "
                                 "sweep")
    max_n_particles_dsmc: int = Field(10_000_000, ge=2, le=268_435_456,
                                      description="cap on n_particles of a sweep with method "
                                      "dsmc (64 bytes a particle, no positions)")
    max_tau_max: float = Field(1e12, gt=0.0, description="cap on tau_max of a sweep")
    max_request_bytes: int = Field(1_048_576, ge=1024, description="cap on a request body")
    max_samples: int = Field(10_000, ge=2, description="cap on samples of a sweep")
    max_snapshot_values: int = Field(4_000_000, ge=1,
                                     description="cap on n_particles x len(snapshot_taus)")
    max_phase_diagram_points: int = Field(200, ge=2, le=1000, description="cap on eps_points "
                                          "of /theory/phase-diagram (about 10 ms a point)")
    max_expensive_requests: int = Field(2, ge=1, le=64, description="phase diagrams computed at "
                                        "once; a request beyond answers 503 with Retry-After")
    retry_after_s: int = Field(5, ge=1, le=3600, description="Retry-After of a 503 answered "
                               "because the storage is unavailable (disk full, read-only, busy)")
    # worker behaviour
    chunk_s: float = Field(0.5, gt=0.0, le=60.0,
                           description="a kernel chunk lasts about this long at most")
    poll_s: float = Field(0.05, gt=0.0, le=60.0, description="idle worker poll interval "
                          "(a read; the write lock is taken only when there is work)")
    heartbeat_s: float = Field(2.0, gt=0.0, le=600.0, description="worker heartbeat interval")
    busy_timeout_s: float = Field(10.0, gt=0.0, le=600.0, description="SQLite busy timeout")
    migration_timeout_s: float = Field(
        600.0, gt=0.0, le=86400.0, description="how long opening the database waits for "
        "another process migrating its schema (the busy timeout applies again after; "
        "migration 4 takes about 5-8 s per 100 000 jobs)")
    # the executor (executors/): local worker processes, or a Dask cluster fed by a dispatcher
    executor: Literal["local", "dask"] = Field(
        "local", description="where jobs run: local (worker processes) or dask (a "
        "roughgas-dispatcher feeding a Dask cluster)")
    dask_scheduler: str | None = Field(
        None, description="address of a running Dask scheduler, e.g. tcp://host:8786")
    dask_cluster: Literal["local", "jobqueue"] | None = Field(
        None, description="start a cluster instead of --dask-scheduler: local "
        "(distributed.LocalCluster) or jobqueue (dask-jobqueue, configured by jobqueue.yaml)")
    dask_jobqueue: str = Field(
        "slurm", pattern="^(slurm|pbs|sge|lsf|htcondor|moab|oar|local)$",
        description="the dask-jobqueue cluster class of --dask-cluster jobqueue (local: its "
        "stand-in for a batch system)")
    min_workers: int = Field(0, ge=0, le=100_000,
                             description="fewest Dask workers of an adaptive jobqueue cluster")
    max_workers: int = Field(default_factory=lambda: os.cpu_count() or 1, ge=1, le=100_000,
                             description="most Dask workers of an adaptive jobqueue cluster; "
                             "the workers of a local cluster")
    in_flight_factor: float = Field(2.0, ge=1.0, le=100.0,
                                    description="Dask tasks in flight per thread of the cluster")
    dispatcher_id: str | None = Field(
        None, max_length=200, description="the dispatcher's lease owner id, stable across "
        "restarts (default dispatcher@HOST)")
    dask_timeout_s: float = Field(5.0, gt=0.0, le=600.0,
                                  description="timeout of a connection to the Dask scheduler")

    @field_validator("api_token")
    @classmethod
    def _strip_token(cls, token: str | None) -> str | None:
        return token.strip() if token is not None else None

    @property
    def auth(self) -> Literal["token", "none"]:
        """"token" when mutating requests need the bearer token, "none" when they do not."""
        return "token" if self.api_token else "none"

    def auth_warning(self) -> str | None:
        """What to warn about at start when the API is open to mutations (None when it is not,
        or when it is on purpose: no ROUGHGAS_API_TOKEN and a loopback address)."""
        if self.api_token:
            return None
        why = ("ROUGHGAS_API_TOKEN is set but empty" if self.api_token is not None else
               "ROUGHGAS_API_TOKEN is not set" if not _loopback(self.host) else None)
        if why is None:
            return None
        return (f"{why}: authentication is OFF, anyone who reaches {self.host}:{self.port} may "
                "submit and cancel sweeps; set ROUGHGAS_API_TOKEN to a secret to require it")


def _loopback(host: str) -> bool:
    return host in ("localhost", "::1") or host.startswith("127.")


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    return Settings()
