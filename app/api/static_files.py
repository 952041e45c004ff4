"""Files served from a folder by starlette's ``StaticFiles``: the operator page (static/)
and the offline API docs' assets.

starlette finds the file inside the folder (never outside it), answers conditional
requests (``If-None-Match``, ``If-Modified-Since``) with 304, and sends the ETag and
Last-Modified of every file. On top of it: only the names the folder's owner admits,
each with its media type, and the owner's ``Cache-Control`` (the page's files
``no-cache``, so a browser revalidates every load, cheaply with a 304, and never runs
yesterday's script against today's API). The security headers are the middleware's
(``app.api.security_headers``), as on every response.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from pathlib import Path

from starlette.datastructures import Headers
from starlette.exceptions import HTTPException
from starlette.responses import FileResponse, Response
from starlette.staticfiles import NotModifiedResponse, StaticFiles
from starlette.types import Scope

from app.errors import NotFoundError

PAGE_FILE_NAME = re.compile(r"^[a-z0-9][a-z0-9_-]{0,63}\.(html|js|css|svg|png|ico)$")
PAGE_MEDIA_TYPES = {
    "html": "text/html; charset=utf-8",
    "js": "text/javascript; charset=utf-8",
    "css": "text/css; charset=utf-8",
    "svg": "image/svg+xml",
    "png": "image/png",
    "ico": "image/x-icon",
}
NO_CACHE = {"Cache-Control": "no-cache"}


def page_media_type(name: str) -> str | None:
    """The media type of one of the operator page's files; None for any other name (no
    hidden files, no Python, nothing in a subfolder)."""
    match = PAGE_FILE_NAME.fullmatch(name)
    return None if match is None else PAGE_MEDIA_TYPES[match.group(1)]


class ServedFiles(StaticFiles):
    """``StaticFiles`` over one folder, for the names ``media_type_of`` admits only.

    ``missing(name)`` says in words why there is no such file (a 404 problem).
    """

    def __init__(
        self,
        directory: Path,
        media_type_of: Callable[[str], str | None],
        cache_control: str,
        missing: Callable[[str], str],
    ) -> None:
        super().__init__(directory=directory)
        self._media_type_of = media_type_of
        self._cache = {"Cache-Control": cache_control}
        self._missing = missing

    async def serve(self, name: str, scope: Scope) -> Response:
        """The file ``name`` for this request: 200, or 304 when the browser has it."""
        if self._media_type_of(name) is None:
            raise NotFoundError(self._missing(name))
        try:
            return await self.get_response(name, scope)
        except HTTPException as exc:
            if exc.status_code != 404:
                raise
            raise NotFoundError(self._missing(name)) from exc

    def file_response(
        self,
        full_path: str | os.PathLike[str],
        stat_result: os.stat_result,
        scope: Scope,
        status_code: int = 200,
    ) -> Response:
        response = FileResponse(
            full_path,
            status_code=status_code,
            stat_result=stat_result,
            media_type=self._media_type_of(os.path.basename(full_path)),
            headers=self._cache,
        )
        if self.is_not_modified(response.headers, Headers(scope=scope)):
            return NotModifiedResponse(response.headers)  # keeps the ETag and Cache-Control
        return response


def page_files(directory: Path) -> ServedFiles:
    """The operator page's folder (static/)."""
    return ServedFiles(
        directory,
        page_media_type,
        NO_CACHE["Cache-Control"],
        lambda name: f"no file '{name}' in the console's static folder",
    )
