"""Security headers on every HTTP response (ASGI middleware): one policy, set in one place.

Every response gets ``Content-Security-Policy``, ``X-Content-Type-Options: nosniff``,
``Referrer-Policy: no-referrer`` and ``X-Frame-Options: SAMEORIGIN``, replacing any a
route set. The policies (docs/security.md has them verbatim) name no other origin:

- ``page_policy``, for everything but the two below: scripts, styles, frames, images
  and workers from the console's own origin only; connections to it over HTTP and its
  WebSocket (``ws://`` and ``wss://`` of the request's host, spelled out for browsers
  whose ``'self'`` does not cover WebSockets); no plugins, no ``<base>``, forms post
  only here, and only the console's own pages may frame it.
- ``scene_policy``, for viser's client page at ``/scene/``, which the operator page
  embeds in an iframe. That page is one self-contained file: an inline bootstrap script
  decompresses the client with WebAssembly, then inserts it as an inline module script
  and its CSS as an inline ``<style>``; the client fetches its WebAssembly and an HDR
  map from ``data:`` URLs and runs workers from ``blob:`` URLs. So the scene allows the
  two inline scripts by SHA-256 (computed from viser's installed page, so not
  ``'unsafe-inline'``: an injected event handler still cannot run), ``'wasm-unsafe-eval'``,
  inline styles (the inserted stylesheet, Mantine's runtime styles), ``data:``/``blob:``
  for connections, images and fonts, ``blob:`` workers. Not ``'unsafe-eval'``: only
  viser's Gaussian-splat sorter wants it, and the console draws no splats. When the page
  is not in the form viser 1.1 builds, the hashes give way to ``'unsafe-inline'``
  scripts, with a warning in the log.
- ``docs_policy``, for the API docs at /docs (app.api.docs): Swagger UI from the
  console's own copy; only its inline styles and ``blob:`` workers go beyond the page
  policy.

A 500 from the catch-all exception handler leaves through Starlette's
ServerErrorMiddleware, outside every middleware added to the app: that handler sets
``headers_for(scope)`` itself.

The server's log lines leave the console too: uvicorn logs each request line with its
query, and at debug level the headers. A WebSocket client that cannot set headers may
put its token in ``?token=`` (telemetry takes it), so the middleware also installs
``RedactTokens`` on uvicorn's loggers: a token in a query, a bearer header or the
session cookie is logged as ``[redacted]``.
"""

from __future__ import annotations

import base64
import hashlib
import html
import importlib.util
import logging
import re
from collections.abc import Iterable
from functools import cache
from pathlib import Path

from starlette.datastructures import MutableHeaders
from starlette.types import ASGIApp, Message, Receive, Scope, Send

log = logging.getLogger("cdpr.api")

SCENE_PATHS = frozenset({"/scene/"})
DOCS_PATHS = frozenset({"/docs"})
_HOST = re.compile(r"^[A-Za-z0-9.-]+(:[0-9]{1,5})?$|^\[[0-9A-Fa-f:.]+\](:[0-9]{1,5})?$")
_COMMON = ("object-src 'none'", "base-uri 'none'", "form-action 'self'", "frame-ancestors 'self'")
# viser's build: <script data-p="<base88 of zstd(css + js)>" data-ss=.. data-cs=..>bootstrap
_VISER_SCRIPT = re.compile(
    rb'<script data-p="([^"]*)" data-ss="(\d+)" data-cs="(\d+)">(.*?)</script>', re.S
)
_BASE88 = (
    "!#$%()*+,-./0123456789:;=?@ABCDEFGHIJKLMNOPQRSTUVWXYZ[\\]^_abcdefghijklmnopqrstuvwxyz{|}~"
)


def _policy(directives: Iterable[str]) -> str:
    return "; ".join([*directives, *_COMMON])


def _connect(host: str | None, *also: str) -> str:
    own = f" ws://{host} wss://{host}" if host and _HOST.fullmatch(host) else ""
    return " ".join([f"connect-src 'self'{own}", *also])


def page_policy(host: str | None) -> str:
    """The console's pages and the API: nothing but this origin."""
    return _policy(
        [
            "default-src 'self'",
            "script-src 'self'",
            "style-src 'self'",
            "img-src 'self' data:",
            "font-src 'self'",
            _connect(host),
            "frame-src 'self'",
            "worker-src 'self'",
        ]
    )


def scene_policy(host: str | None, script_hashes: tuple[str, ...] | None) -> str:
    """viser's client page: its two inline scripts by hash, WebAssembly, inline styles."""
    scripts = " ".join(f"'{h}'" for h in script_hashes) if script_hashes else "'unsafe-inline'"
    return _policy(
        [
            "default-src 'self'",
            f"script-src 'self' {scripts} 'wasm-unsafe-eval'",
            "style-src 'self' 'unsafe-inline'",
            "img-src 'self' data: blob:",
            "font-src 'self' data:",
            _connect(host, "data:", "blob:"),  # it fetches its WebAssembly and HDR map from data:
            "worker-src 'self' blob:",
        ]
    )


def docs_policy() -> str:
    """The API docs (Swagger UI): served here, started by a script from /static/."""
    return _policy(
        [
            "default-src 'self'",
            "script-src 'self'",
            "style-src 'self' 'unsafe-inline'",  # it sets style attributes and <style> tags
            "img-src 'self' data:",
            "font-src 'self' data:",
            "connect-src 'self'",
            "worker-src 'self' blob:",
        ]
    )


def _sha256(source: bytes) -> str:
    return "sha256-" + base64.b64encode(hashlib.sha256(source).digest()).decode()


def _base88(text: str) -> bytes:
    """viser's binary-to-text encoding: 5 characters per 4 bytes, big-endian."""
    index = {c: i for i, c in enumerate(_BASE88)}
    out = bytearray()
    whole, rest = divmod(len(text), 5)
    for start in range(0, whole * 5, 5):
        value = 0
        for ch in text[start : start + 5]:
            value = value * 88 + index[ch]
        out += value.to_bytes(4, "big")
    if rest:
        value = 0
        for ch in text[whole * 5 :]:
            value = value * 88 + index[ch]
        out += value.to_bytes(rest - 1, "big")
    return bytes(out)


def viser_script_hashes(page: bytes) -> tuple[str, ...] | None:
    """The CSP hashes of the bootstrap script and the client module script it inserts,
    or None when ``page`` is not in the form viser 1.1 builds."""
    found = _VISER_SCRIPT.search(page)
    if found is None:
        return None
    payload, css_size, code_size, bootstrap = found.groups()
    try:
        import zstandard  # viser's own dependency: there whenever viser is
    except ImportError:
        return None
    size = int(css_size) + int(code_size)
    try:
        packed = _base88(html.unescape(payload.decode("ascii")))
        unpacked = zstandard.ZstdDecompressor().decompress(packed, max_output_size=size)
    except (KeyError, ValueError, zstandard.ZstdError):
        return None
    code = unpacked[int(css_size) : size]  # the browser hashes the text it inserts, as UTF-8
    return (_sha256(bootstrap), _sha256(code))


@cache
def _installed_viser_hashes() -> tuple[str, ...] | None:
    spec = importlib.util.find_spec("viser")  # finds the package without importing it
    if spec is None or spec.origin is None:
        return None
    page = Path(spec.origin).parent / "client" / "build" / "index.html"
    hashes = viser_script_hashes(page.read_bytes()) if page.is_file() else None
    if hashes is None:
        log.warning("scene page: viser's inline scripts not found; allowing inline scripts")
    return hashes


SERVER_LOGGERS = ("uvicorn.error", "uvicorn.access")
_SECRETS = re.compile(
    r"(?P<keep>[?&]token=|authorization:\s*bearer\s+|cdpr_token=)[^\s&;\"']+", re.IGNORECASE
)


class RedactTokens(logging.Filter):
    """Rewrites a log record so no token in a query, bearer header or cookie survives."""

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        if _SECRETS.sub(_HIDDEN, message) == message:
            return True
        # Redact msg and each argument in place: uvicorn's access formatter unpacks the
        # arguments (client, method, path, version, status) and fails on a flattened record.
        if isinstance(record.args, tuple):
            record.args = tuple(_redact(a) for a in record.args)
            record.msg = _redact(record.msg)
        if _SECRETS.sub(_HIDDEN, record.getMessage()) != record.getMessage():
            record.msg, record.args = _SECRETS.sub(_HIDDEN, message), None  # split across args
        return True


_HIDDEN = r"\g<keep>[redacted]"


def _redact(value: object) -> object:
    return _SECRETS.sub(_HIDDEN, value) if isinstance(value, str) else value


def redact_tokens_in_server_logs() -> None:
    """Install RedactTokens on uvicorn's loggers, once (logging.config keeps filters)."""
    for name in SERVER_LOGGERS:
        logger = logging.getLogger(name)
        if not any(isinstance(f, RedactTokens) for f in logger.filters):
            logger.addFilter(RedactTokens())


class SecurityHeaders:
    """Sets the security headers on every HTTP response, replacing any a route set;
    and keeps tokens out of the server's log lines (``redact_tokens_in_server_logs``)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app
        redact_tokens_in_server_logs()  # built with the app's middleware: before any request

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        wanted = headers_for(scope)

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = MutableHeaders(scope=message)
                for name, value in wanted.items():
                    headers[name] = value
            await send(message)

        await self.app(scope, receive, send_with_headers)


def headers_for(scope: Scope) -> dict[str, str]:
    """The security headers of a response to the HTTP request ``scope``."""
    path: str = scope["path"]
    host = dict(scope.get("headers", [])).get(b"host", b"").decode("latin-1") or None
    if path in SCENE_PATHS:
        policy = scene_policy(host, _installed_viser_hashes())
    elif path in DOCS_PATHS:
        policy = docs_policy()
    else:
        policy = page_policy(host)
    return {
        "Content-Security-Policy": policy,
        "X-Content-Type-Options": "nosniff",
        "Referrer-Policy": "no-referrer",
        "X-Frame-Options": "SAMEORIGIN",
    }
