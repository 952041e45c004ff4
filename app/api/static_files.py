"""The operator page's files (static/), served by starlette's ``StaticFiles``.

starlette finds the file inside the folder (never outside it), answers conditional
requests (``If-None-Match``, ``If-Modified-Since``) with 304, and sends the ETag and
Last-Modified of every file. On top of it: only the page's own kinds of file by name
(no hidden files, no Python), each with its media type, and ``Cache-Control: no-cache``,
so that a browser revalidates every load (cheap: 304) and never runs yesterday's script
against today's API. The security headers are the middleware's
(``app.api.security_headers``), as on every response.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from starlette.datastructures import Headers
from starlette.exceptions import HTTPException
from starlette.responses import FileResponse, Response
from starlette.staticfiles import NotModifiedResponse, StaticFiles
from starlette.types import Scope

from app.errors import NotFoundError

STATIC_NAME = re.compile(r"^[a-z0-9][a-z0-9_-]{0,63}\.(html|js|css|svg|png|ico)$")
MEDIA_TYPES = {
    "html": "text/html; charset=utf-8",
    "js": "text/javascript; charset=utf-8",
    "css": "text/css; charset=utf-8",
    "svg": "image/svg+xml",
    "png": "image/png",
    "ico": "image/x-icon",
}
NO_CACHE = {"Cache-Control": "no-cache"}


class PageFiles(StaticFiles):
    """``StaticFiles`` over one folder, for the names ``STATIC_NAME`` admits only."""

    def __init__(self, directory: Path) -> None:
        super().__init__(directory=directory)

    async def serve(self, name: str, scope: Scope) -> Response:
        """The file ``name`` for this request (200, or 304 when the browser has it);
        NotFoundError in words for a name that is not one of the page's files."""
        if not STATIC_NAME.fullmatch(name):
            raise NotFoundError(f"no file '{name}' in the console's static folder")
        try:
            return await self.get_response(name, scope)
        except HTTPException as exc:
            if exc.status_code != 404:
                raise
            raise NotFoundError(f"no file '{name}' in the console's static folder") from exc

    def file_response(
        self,
        full_path: str | os.PathLike[str],
        stat_result: os.stat_result,
        scope: Scope,
        status_code: int = 200,
    ) -> Response:
        media = MEDIA_TYPES[os.fspath(full_path).rsplit(".", 1)[1]]
        response = FileResponse(
            full_path,
            status_code=status_code,
            stat_result=stat_result,
            media_type=media,
            headers=NO_CACHE,
        )
        if self.is_not_modified(response.headers, Headers(scope=scope)):
            return NotModifiedResponse(response.headers)  # keeps the ETag and Cache-Control
        return response
