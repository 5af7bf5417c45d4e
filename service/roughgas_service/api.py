"""The HTTP API (FastAPI): thin routes over storage (results) and theory (pure functions).

Only this module knows HTTP.  ``create_app(settings, storage)`` builds the app; the module-level
``app`` (for ``uvicorn roughgas_service.api:app``) reads ``get_settings()``.  ``roughgas-server``
(server.py) runs it under uvicorn next to its worker processes; no kernel runs in this process
(``binding`` is imported only to check parameters and read the kernel version).

Conventions: every route is a plain ``def`` (run in the threadpool; SQLite and the theory are
blocking); invalid input gives 422 with ``detail`` a list of ``{field, loc, msg, allowed}``;
unknown ids 404; a request body over ROUGHGAS_MAX_REQUEST_BYTES 413; with ROUGHGAS_API_TOKEN set
every POST needs ``Authorization: Bearer <token>`` (401 otherwise).  Non-finite floats never
break a response: +-inf is written as "inf"/"-inf" and NaN as null (mu = inf as "inf").
"""
from __future__ import annotations

import csv
import hmac
import io
import json
import math
from typing import Annotated, Any, Literal

import numpy as np
from fastapi import Depends, FastAPI, HTTPException, Path, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response

from . import __version__, analysis, theory
from .binding import kernel_build, kernel_version
from .executors.status import executor_health
from .models import (ALLOWED, AsymptoteOut, AsymptoteQuery, CriticalOut, CriticalQuery,
                     CurveOut, CurveQuery, FieldProblem, HealthOut, HistogramsOut, JobOut,
                     JobPage, PhaseDiagramOut, PhaseDiagramQuery, SnapshotsOut, SweepCreatedOut,
                     SweepOut, SweepPage, SweepRequest, TheoryCurveOut)
from .jobs import JOB_STATES, job_progress
from .settings import Settings, get_settings
from .storage import Catalog, JobRecord, SQLiteStorage, SweepRecord
from .ui import router as ui_router

State = Literal["queued", "running", "done", "failed", "cancelled"]
JobId = Annotated[int, Path(ge=1, le=2**63 - 1, description="job id")]
SweepId = Annotated[int, Path(ge=1, le=2**63 - 1, description="sweep id")]
Limit = Annotated[int, Query(ge=1, le=500, description="page size")]
Offset = Annotated[int, Query(ge=0, le=2**62, description="items to skip")]


# ------------------------------------------------------------------------- JSON
def _sanitize(obj: Any) -> Any:
    if isinstance(obj, float):
        if math.isfinite(obj):
            return obj
        return None if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    if isinstance(obj, dict):
        return {k: _sanitize(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_sanitize(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _sanitize(obj.tolist())
    if isinstance(obj, np.generic):
        return _sanitize(obj.item())
    return obj


class SafeJSONResponse(JSONResponse):
    """JSON that never fails on inf/NaN (see the module docstring)."""

    def render(self, content: Any) -> bytes:
        try:
            text = json.dumps(content, ensure_ascii=False, allow_nan=False,
                              separators=(",", ":"))
        except (ValueError, TypeError):
            text = json.dumps(_sanitize(content), ensure_ascii=False, allow_nan=False,
                              separators=(",", ":"))
        return text.encode("utf-8")


# ------------------------------------------------------------------------- errors
def _field_of(loc: tuple | list) -> str:
    parts = [p for p in loc if p not in ("body", "query", "path") and not isinstance(p, int)]
    # pydantic adds the validator name for function validators; keep the field
    parts = [p for p in parts if not str(p).startswith(("function-", "constrained-"))]
    return str(parts[0]) if parts else "body"


def _problem(field: str, msg: str, loc: Any = None, type_: str = "value_error",
             allowed: str | None = None) -> dict[str, Any]:
    return {"field": field, "loc": list(loc) if loc is not None else [field],
            "msg": msg if msg.startswith(field + ":") else f"{field}: {msg}", "type": type_,
            "allowed": allowed if allowed is not None else ALLOWED.get(field)}


def _validation_problems(exc: RequestValidationError) -> list[dict[str, Any]]:
    out = []
    for err in exc.errors():
        loc = tuple(err.get("loc", ()))
        msg = str(err.get("msg", "invalid"))
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, "):]
        field = _field_of(loc)
        if field == "body" and ":" in msg.split(" ", 1)[0]:
            field = msg.split(":", 1)[0]  # model validators name the field first
        if field == "body" and err.get("type") == "json_invalid":
            msg = f"invalid JSON: {msg}"
        allowed = None
        if err.get("type") == "extra_forbidden":
            allowed = "no such field; see the schema at /docs"
        out.append(_problem(field, msg, [str(x) for x in loc], str(err.get("type")), allowed))
    return out


def _theory_error(exc: ValueError) -> HTTPException:
    msg = str(exc)
    head = msg.split(" ", 1)[0].rstrip(":")
    field = head if head in ALLOWED or head in ("mu", "eps", "beta0", "beta_min", "q", "R0") \
        else "params"
    return HTTPException(422, detail=[_problem(field, msg)])


# ------------------------------------------------------------------------- middleware
class BodyLimit:
    """ASGI middleware: 413 for request bodies over ``limit`` bytes (Content-Length or
    streamed)."""

    def __init__(self, app, limit: int):
        self.app, self.limit = app, limit

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        for name, value in scope.get("headers", []):
            if name == b"content-length":
                try:
                    too_big = int(value) > self.limit
                except ValueError:
                    too_big = False
                if too_big:
                    return await self._reject(send)
        seen = 0

        async def limited():
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.limit:
                    raise _TooLarge()
            return message

        try:
            await self.app(scope, limited, send)
        except _TooLarge:
            await self._reject(send)

    async def _reject(self, send):
        body = json.dumps({"detail": [_problem(
            "body", f"request body exceeds {self.limit} bytes (ROUGHGAS_MAX_REQUEST_BYTES)",
            allowed=f"at most {self.limit} bytes")]}).encode()
        await send({"type": "http.response.start", "status": 413,
                    "headers": [(b"content-type", b"application/json"),
                                (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})


class _TooLarge(Exception):
    pass


# ------------------------------------------------------------------------- conversion
def job_out(job: JobRecord) -> dict[str, Any]:
    return {"id": job.id, "identity": job.identity, "state": job.state, "params": job.params,
            "seed": job.seed, "kernel_version": job.kernel_version, "attempts": job.attempts,
            "priority": job.priority,
            "progress": {"tau": job.progress_tau, "collisions": job.progress_collisions,
                         "fraction": job_progress(job.state, job.progress_tau,
                                                  job.params.get("tau_max"))},
            "error": job.error, "summary": job.summary, "created_at": job.created_at,
            "started_at": job.started_at, "finished_at": job.finished_at,
            "sweep_ids": job.sweep_ids}


def page(found: tuple[list[Any], int], convert, limit: int, offset: int) -> dict[str, Any]:
    """A page of a listing: (records, total) from storage, each record converted."""
    items, total = found
    return {"items": [convert(r) for r in items], "total": total, "limit": limit,
            "offset": offset}


def sweep_out(s: SweepRecord) -> dict[str, Any]:
    return {"id": s.id, "label": s.spec.get("label"), "state": s.state, "n_jobs": s.n_jobs,
            "counts": s.counts, "progress": s.progress, "seed": s.seed, "priority": s.priority,
            "cancelled": s.cancelled, "created_at": s.created_at, "spec": s.spec}


# ------------------------------------------------------------------------- the app
def create_app(settings: Settings | None = None, storage: Catalog | None = None) -> FastAPI:
    settings = settings or get_settings()
    store: Catalog = storage or SQLiteStorage(settings.db, busy_timeout_s=settings.busy_timeout_s)
    kversion = kernel_version()

    app = FastAPI(title="roughgas", version=__version__,
                  description="Sweeps of the rough-sphere cooling kernel, with the HCS theory "
                              "beside every result.",
                  default_response_class=SafeJSONResponse)
    app.state.settings, app.state.storage = settings, store
    app.add_middleware(BodyLimit, limit=settings.max_request_bytes)

    @app.exception_handler(RequestValidationError)
    def _on_validation(request: Request, exc: RequestValidationError):
        return SafeJSONResponse({"detail": _validation_problems(exc)}, status_code=422)

    @app.exception_handler(FieldProblem)
    def _on_problem(request: Request, exc: FieldProblem):
        return SafeJSONResponse({"detail": [_problem(exc.field, exc.message,
                                                     allowed=exc.allowed)]},
                                status_code=exc.status)

    def require_token(request: Request) -> None:
        token = settings.api_token
        if not token:
            return
        header = request.headers.get("authorization", "")
        scheme, _, given = header.partition(" ")
        if scheme.lower() != "bearer" or not hmac.compare_digest(given.strip().encode(),
                                                                 token.encode()):
            raise HTTPException(401, detail=[_problem(
                "authorization", "a valid 'Authorization: Bearer <token>' header is required "
                "(ROUGHGAS_API_TOKEN is set)", allowed="Bearer <token>")],
                headers={"WWW-Authenticate": "Bearer"})

    Auth = Depends(require_token)

    def _found(record, kind: str, record_id: int):
        """The record storage returned, or 404 when it returned None."""
        if record is None:
            raise HTTPException(404, detail=f"{kind} {record_id} not found")
        return record

    def _job(job_id: int) -> JobRecord:
        return _found(store.get_job(job_id), "job", job_id)

    def _sweep(sweep_id: int) -> SweepRecord:
        return _found(store.get_sweep(sweep_id), "sweep", sweep_id)

    # -- health --------------------------------------------------------------------------
    @app.get("/health", response_model=HealthOut, tags=["service"])
    def health():
        workers = store.workers_alive(3 * settings.heartbeat_s + 2.0)
        depth = store.queue_depth()
        schema = getattr(store, "schema_version", 0)
        return {"status": "ok", "version": __version__, "kernel_version": kversion,
                "kernel_build": kernel_build(),
                "schema_version": schema, "workers_alive": len(workers),
                "workers": [{"id": w.id, "pid": w.pid, "host": w.host, "last_seen": w.last_seen,
                             "job_id": w.job_id} for w in workers],
                "queue_depth": depth.get("queued", 0), "jobs": depth,
                "executor": executor_health(settings)}

    # -- sweeps --------------------------------------------------------------------------
    @app.post("/sweeps", status_code=201, response_model=SweepCreatedOut, tags=["sweeps"],
              dependencies=[Auth])
    def create_sweep(req: SweepRequest):
        specs = req.expand(settings, kversion)
        created = store.create_sweep(req.model_dump(mode="json"), req.seed, req.priority, specs,
                                     force=req.force)
        return {"sweep": sweep_out(created.sweep), "jobs_new": created.new,
                "jobs_reused": created.reused, "job_ids": created.job_ids}

    @app.get("/sweeps", response_model=SweepPage, tags=["sweeps"])
    def list_sweeps(state: State | None = None, limit: Limit = 50, offset: Offset = 0):
        return page(store.list_sweeps(state=state, limit=limit, offset=offset), sweep_out,
                    limit, offset)

    @app.get("/sweeps/{sweep_id}", response_model=SweepOut, tags=["sweeps"])
    def get_sweep(sweep_id: SweepId):
        return sweep_out(_sweep(sweep_id))

    @app.post("/sweeps/{sweep_id}/cancel", response_model=SweepOut, tags=["sweeps"],
              dependencies=[Auth])
    def cancel_sweep(sweep_id: SweepId):
        return sweep_out(_found(store.cancel_sweep(sweep_id), "sweep", sweep_id))

    @app.get("/sweeps/{sweep_id}/jobs", response_model=JobPage, tags=["sweeps"])
    def sweep_jobs(sweep_id: SweepId, state: State | None = None, limit: Limit = 50,
                   offset: Offset = 0):
        _sweep(sweep_id)
        return page(store.list_sweep_jobs(sweep_id, state=state, limit=limit, offset=offset),
                    job_out, limit, offset)

    # -- jobs ----------------------------------------------------------------------------
    @app.get("/jobs/{job_id}", response_model=JobOut, tags=["jobs"])
    def get_job(job_id: JobId):
        return job_out(_job(job_id))

    @app.post("/jobs/{job_id}/cancel", response_model=JobOut, tags=["jobs"],
              dependencies=[Auth])
    def cancel_job(job_id: JobId):
        return job_out(_found(store.cancel_job(job_id), "job", job_id))

    def _curve(job: JobRecord) -> dict[str, np.ndarray]:
        curve = store.get_curve(job.id) if job.state == "done" else None
        if curve is None:
            raise HTTPException(409, detail=f"job {job.id} is {job.state}: its curve is stored "
                                            "when it is done")
        return curve

    def _theory_beside(job: JobRecord, curve: dict[str, np.ndarray]) -> dict[str, dict]:
        """Both theories on the job's grid: stored by the worker, or computed (and cached)."""
        summary_th = (job.summary or {}).get("theory", {})
        stored: dict[str, dict] = {}
        for name in analysis.THEORIES:
            if f"theory.{name}.T" in curve:
                stored[name] = {"T": curve[f"theory.{name}.T"], "R": curve[f"theory.{name}.R"]}
            elif "error" in summary_th.get(name, {}):
                stored[name] = {"error": summary_th[name]["error"]}
        if len(stored) == len(analysis.THEORIES):
            return stored
        return analysis.cached_theory_curves(job.params, curve["tau"])

    @app.get("/jobs/{job_id}/curve", response_model=CurveOut, tags=["jobs"],
             responses={200: {"content": {"text/csv": {}}}})
    def job_curve(job_id: JobId, format: Literal["json", "csv"] = "json"):
        job = _job(job_id)
        curve = _curve(job)
        tau = curve["tau"]
        th = _theory_beside(job, curve)
        if format == "csv":
            buf = io.StringIO()
            w = csv.writer(buf, lineterminator="\n")
            sim_cols = ["T", "R", "collisions_per_particle", "collisions", "sliding",
                        "sticking", "floored", "tc_elastic"]
            th_cols = [(n, k) for n in analysis.THEORIES for k in ("T", "R")]
            w.writerow(["tau"] + sim_cols + [f"{k}_{n}" for n, k in th_cols])
            for i in range(tau.size):
                row = [repr(float(tau[i]))] + [repr(float(curve[c][i])) for c in sim_cols]
                for n, k in th_cols:
                    row.append(repr(float(th[n][k][i])) if k in th[n] else "")
                w.writerow(row)
            return Response(buf.getvalue(), media_type="text/csv",
                            headers={"Content-Disposition":
                                     f'attachment; filename="job-{job.id}-curve.csv"'})
        sim = {k: curve[k].tolist() for k in ("T", "R", "collisions_per_particle",
                                              "collisions", "sliding", "sticking", "floored",
                                              "tc_elastic")}
        theo = {n: ({"error": v["error"]} if "error" in v else
                    {"T": v["T"].tolist(), "R": v["R"].tolist()}) for n, v in th.items()}
        return {"job_id": job.id, "tau": tau.tolist(), "simulation": sim, "theory": theo}

    @app.get("/jobs/{job_id}/histograms", response_model=HistogramsOut, tags=["jobs"])
    def job_histograms(job_id: JobId):
        job = _job(job_id)
        if job.state != "done":
            raise HTTPException(409, detail=f"job {job.id} is {job.state}: its histograms are "
                                            "stored when it is done")
        return {"job_id": job.id, "histograms": [
            {"tau": h.tau, "quantity": h.quantity, "edges": h.edges.tolist(),
             "counts": h.counts.tolist(), "excluded": h.excluded}
            for h in store.get_histograms(job.id)]}

    @app.get("/jobs/{job_id}/snapshots", response_model=SnapshotsOut, tags=["jobs"])
    def job_snapshots(job_id: JobId):
        job = _job(job_id)
        if job.state != "done":
            raise HTTPException(409, detail=f"job {job.id} is {job.state}: its snapshots are "
                                            "stored when it is done")
        return {"job_id": job.id, "snapshots": [
            {"tau": s.tau, "v": s.v.tolist(), "w": s.w.tolist()}
            for s in store.get_snapshots(job.id)]}

    # -- theory --------------------------------------------------------------------------
    @app.get("/theory/curve", response_model=TheoryCurveOut, tags=["theory"])
    def theory_curve(p: Annotated[CurveQuery, Query()]):
        kw = {"beta_min": p.beta_min} if p.beta_min > -1.0 else {}
        try:
            c = theory.curve(eps=p.eps, mu=p.mu, beta0=p.beta0, q=p.q, theory=p.theory,
                             R0=p.R0, n=p.n, tau_min=p.tau_min, tau_max=p.tau_max, **kw)
        except ValueError as exc:
            raise _theory_error(exc) from None
        return {"theory": p.theory, "tau": c.tau.tolist(), "T": c.T.tolist(),
                "R": c.R.tolist()}

    @app.get("/theory/critical", response_model=CriticalOut, tags=["theory"])
    def theory_critical(p: Annotated[CriticalQuery, Query()]):
        try:
            m1 = theory.mu1(eps=p.eps, beta0=p.beta0, q=p.q, theory=p.theory)
            m2 = theory.mu2(eps=p.eps, theory=p.theory)
        except ValueError as exc:
            raise _theory_error(exc) from None
        return {"theory": p.theory, "eps": p.eps, "beta0": p.beta0, "q": p.q, "mu1": m1,
                "mu2": m2}

    @app.get("/theory/asymptote", response_model=AsymptoteOut, tags=["theory"])
    def theory_asymptote(p: Annotated[AsymptoteQuery, Query()]):
        try:
            a = theory.asymptote(eps=p.eps, mu=p.mu, beta0=p.beta0, q=p.q, theory=p.theory,
                                 R0=p.R0)
        except ValueError as exc:
            raise _theory_error(exc) from None
        return {"theory": p.theory, "phase": a.phase, "zeros": list(a.zeros),
                "ratio": a.ratio, "reached": a.reached, "mu1": a.mu1, "mu2": a.mu2}

    @app.get("/theory/phase-diagram", response_model=PhaseDiagramOut, tags=["theory"])
    def theory_phase_diagram(p: Annotated[PhaseDiagramQuery, Query()]):
        grid = np.linspace(p.eps_min, p.eps_max, p.eps_points)
        try:
            d = theory.phase_diagram(beta0=p.beta0, eps=grid, q=p.q, theory=p.theory)
        except ValueError as exc:
            raise _theory_error(exc) from None
        return {"theory": p.theory, "beta0": p.beta0, "eps": d.eps.tolist(),
                "mu1": d.mu1.tolist(), "mu2": d.mu2.tolist()}

    app.include_router(ui_router)  # the dashboard under /ui/, and / redirecting there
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


__all__ = ["create_app", "SafeJSONResponse", "JOB_STATES"]
