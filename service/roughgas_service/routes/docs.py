"""/docs (Swagger UI) and /redoc (ReDoc), from assets the API serves itself under
/docs/assets/ (static/docs/: swagger-ui-dist and redoc, vendored with their licences), so that
the documentation works offline and on a cluster without a route to a CDN.

The app must leave FastAPI's own documentation routes out (``FastAPI(docs_url=None,
redoc_url=None)``), or those, which load the assets from a CDN, answer first."""
from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, Request
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
from fastapi.responses import HTMLResponse, Response
from fastapi.staticfiles import StaticFiles

ASSETS = Path(__file__).resolve().parent.parent / "static" / "docs"
assets = StaticFiles(directory=ASSETS)
router = APIRouter(include_in_schema=False)


def _urls(request: Request) -> tuple[str, str]:
    """(the OpenAPI document's URL, the assets' URL prefix), under the app's root path."""
    root = request.scope.get("root_path", "").rstrip("/")
    return root + request.app.openapi_url, root + "/docs/assets"


@router.get("/docs", response_class=HTMLResponse)
def swagger_ui(request: Request) -> HTMLResponse:
    openapi, at = _urls(request)
    return get_swagger_ui_html(
        openapi_url=openapi, title=f"{request.app.title}: API (Swagger UI)",
        swagger_js_url=f"{at}/swagger-ui/swagger-ui-bundle.js",
        swagger_css_url=f"{at}/swagger-ui/swagger-ui.css",
        swagger_favicon_url=f"{at}/swagger-ui/favicon-32x32.png",
        swagger_ui_parameters={"validatorUrl": None})  # no badge from an online validator


@router.get("/redoc", response_class=HTMLResponse)
def redoc(request: Request) -> HTMLResponse:
    openapi, at = _urls(request)
    return get_redoc_html(openapi_url=openapi, title=f"{request.app.title}: API (ReDoc)",
                          redoc_js_url=f"{at}/redoc/redoc.standalone.js",
                          redoc_favicon_url=f"{at}/swagger-ui/favicon-32x32.png",
                          with_google_fonts=False)


@router.get("/docs/assets/{path:path}")
async def docs_asset(path: str, request: Request) -> Response:
    """A vendored asset (StaticFiles refuses paths that leave the folder)."""
    return await assets.get_response(path, request.scope)
