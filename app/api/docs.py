"""The API's interactive docs, ``/docs`` (Swagger UI), served offline.

A plant network has no internet, and FastAPI's own pages load Swagger UI and ReDoc from
a CDN (and fonts from Google), so they came up blank there. These pages load the
scripts and styles that the pinned ``fastapi-offline`` package ships, from
``/docs/assets/``, and start them from the console's own ``/static/docs-swagger.js``:
no inline script, nothing from another host (app.api.security_headers gives them a
policy that allows only this origin).

There is no ``/redoc``: ReDoc's standalone build draws its maker's logo from
cdn.redoc.ly, unconditionally. Swagger UI covers the same schema, and ``/openapi.json``
feeds any other viewer.
"""

from __future__ import annotations

import html
from pathlib import Path

import fastapi_offline
from fastapi import APIRouter, Request, Response
from fastapi.responses import HTMLResponse

from app.api.static_files import ServedFiles

router = APIRouter(include_in_schema=False)

ASSETS_DIR = Path(fastapi_offline.__file__).resolve().parent / "static"
ASSETS = {
    "swagger-ui-bundle.js": "text/javascript; charset=utf-8",
    "swagger-ui.css": "text/css; charset=utf-8",
    "favicon.png": "image/png",
}
# The assets change only with the pinned package: a day in the browser's cache is safe.
CACHE = {"Cache-Control": "public, max-age=86400"}


def _page(title: str, head: str, body: str) -> HTMLResponse:
    return HTMLResponse(
        "<!doctype html>\n<html lang='en'><head><meta charset='utf-8'>"
        f"<title>{html.escape(title)}</title>"
        "<link rel='icon' type='image/png' href='/docs/assets/favicon.png'>"
        f"{head}</head><body>{body}</body></html>\n",
        headers={"Cache-Control": "no-cache"},
    )


@router.get("/docs")
def swagger_ui() -> HTMLResponse:
    return _page(
        "Cable-robot inspection console: API",
        "<link rel='stylesheet' href='/docs/assets/swagger-ui.css'>",
        "<div id='swagger-ui'></div>"
        "<script src='/docs/assets/swagger-ui-bundle.js'></script>"
        "<script src='/static/docs-swagger.js'></script>",
    )


ASSET_FILES = ServedFiles(
    ASSETS_DIR,
    ASSETS.get,
    CACHE["Cache-Control"],
    lambda name: f"no docs asset '{name}': there are {', '.join(sorted(ASSETS))}",
)


@router.get("/docs/assets/{name}")
async def asset(name: str, request: Request) -> Response:
    return await ASSET_FILES.serve(name, request.scope)
