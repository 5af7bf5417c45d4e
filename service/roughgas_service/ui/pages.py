"""The dashboard's routes: ``/`` redirects to ``/ui/``, five server-rendered pages and their
static files.

The pages are Jinja2 shells (layout, headings, the form); the data comes from the JSON API,
fetched by the page's script from the browser exactly as the client fetches it, so this router
reads nothing from storage.  Routes are left out of the OpenAPI document.  The app factory wires
the whole dashboard with ``app.include_router(ui.router)``.
"""
from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, Path as PathParam, Request
from fastapi.responses import HTMLResponse, RedirectResponse, Response
from fastapi.staticfiles import StaticFiles
from fastapi.templating import Jinja2Templates

from .. import __version__
from .form import sweep_form_fields

HERE = Path(__file__).resolve().parent
templates = Jinja2Templates(directory=HERE / "templates")
static_files = StaticFiles(directory=HERE / "static")

router = APIRouter(include_in_schema=False)
RecordId = Annotated[int, PathParam(ge=1, le=2**63 - 1)]


def _page(request: Request, template: str, title: str, **context: Any) -> HTMLResponse:
    """A page of the dashboard; ``root`` prefixes every link and API call (the app may be
    served under a root path)."""
    return templates.TemplateResponse(request, template, {
        "title": title, "root": request.scope.get("root_path", "").rstrip("/"),
        "version": __version__, **context})


@router.get("/")
def root(request: Request) -> RedirectResponse:
    return RedirectResponse(request.scope.get("root_path", "").rstrip("/") + "/ui/")


@router.get("/ui/", response_class=HTMLResponse)
def sweeps_page(request: Request) -> HTMLResponse:
    return _page(request, "sweeps.html", "Sweeps", page="sweeps")


@router.get("/ui/sweeps/{sweep_id}", response_class=HTMLResponse)
def sweep_page(request: Request, sweep_id: RecordId) -> HTMLResponse:
    return _page(request, "sweep.html", f"Sweep {sweep_id}", page="sweep", sweep_id=sweep_id)


@router.get("/ui/jobs/{job_id}", response_class=HTMLResponse)
def job_page(request: Request, job_id: RecordId) -> HTMLResponse:
    return _page(request, "job.html", f"Job {job_id}", page="job", job_id=job_id)


@router.get("/ui/phase-diagram", response_class=HTMLResponse)
def phase_diagram_page(request: Request) -> HTMLResponse:
    """Query parameters (read by the page's script): ``sweep``, ``beta0``, ``theory``."""
    return _page(request, "phase.html", "Phase diagram", page="phase")


@router.get("/ui/new", response_class=HTMLResponse)
def new_sweep_page(request: Request) -> HTMLResponse:
    return _page(request, "new.html", "New sweep", page="new",
                 fields=sweep_form_fields(request.app.openapi()))


@router.get("/ui/static/{path:path}")
async def static(path: str, request: Request) -> Response:
    """The dashboard's scripts, styles and the vendored uPlot (StaticFiles refuses paths that
    leave the folder).  ``no-cache``: the browser revalidates (a 304 while unchanged), so the
    page's scripts never mix two versions after an upgrade."""
    response = await static_files.get_response(path, request.scope)
    response.headers["Cache-Control"] = "no-cache"
    return response
