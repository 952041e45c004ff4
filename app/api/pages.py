"""The operator's page: ``/`` (plain HTML/JS/CSS from static/), the login cookie, and the
3D scene under ``/scene/``.

The scene is viser's prebuilt client page, served here; it opens its WebSocket on its own
URL (``ws://<host>/scene``), which this router proxies to viser's loopback-only port,
passing the ``viser-v<version>`` subprotocol through. The operator opens one port. viser's
port admits only this proxy: it sends the scene's per-start key, which no browser can send
(app/scene/gate.py).

Authentication: ``POST /login`` checks a token and sets it as the ``cdpr_token`` cookie
(http-only, SameSite=Strict, Secure off loopback), which the REST API and the scene accept.
The scene (page and WebSocket) needs the operator role: its panel moves the robot.
Wrong tokens count against the sign-in throttle (app.api.throttle); another origin's page
may not sign in or out (app.api.origin); over plain http off loopback, where the browser
would drop the Secure cookie, the sign-in is refused with the reason (docs/http_boundary.md).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from fastapi import APIRouter, Request, Response, WebSocket
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict, Field
from starlette.websockets import WebSocketDisconnect, WebSocketState
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed, InvalidHandshake

from app.api.deps import (
    COOKIE,
    Operator,
    ServicesDep,
    Viewer,
    authenticate,
    client_address,
    throttle,
)
from app.api.origin import require_own_origin
from app.api.schemas import Problem
from app.api.static_files import NO_CACHE, page_files
from app.api.wire.scene import SceneState
from app.auth import UnauthorizedError
from app.errors import AppError, ForbiddenError, NotFoundError
from app.scene.who import OPERATOR_HEADER, header_value
from app.services import Services

router = APIRouter(tags=["console page"])

STATIC_DIR = Path(__file__).resolve().parents[2] / "static"
COOKIE_MAX_AGE_S = 12 * 3600
LOOPBACK_HOSTS = frozenset({"127.0.0.1", "localhost", "::1"})
# The security headers (CSP, X-Frame-Options, ...) are app.api.security_headers' alone.
PAGE_FILES = page_files(STATIC_DIR)
UPSTREAM_MAX_BYTES = 64 * 1024 * 1024  # viser allows 50 MB messages (renders)
# The upstream handshake carries the scene's key, and websockets logs every header at debug:
# this logger stays at INFO whatever the log level, so the key is never written out.
UPSTREAM_LOG = logging.getLogger("cdpr.scene.upstream")
UPSTREAM_LOG.setLevel(logging.INFO)


class LoginIn(BaseModel):
    """A token from CDPR_API_TOKENS or data/api_token."""

    model_config = ConfigDict(extra="forbid")

    token: str = Field(min_length=1, max_length=200, description="The API token")


class SessionOut(BaseModel):
    role: str = Field(description="'viewer' or 'operator'")


def _is_loopback(host: str | None) -> bool:
    return (host or "").strip("[]").lower() in LOOPBACK_HOSTS


@router.get("/", include_in_schema=False)
async def console_page(request: Request) -> Response:
    return await PAGE_FILES.serve("index.html", request.scope)


@router.get("/static/{name}", include_in_schema=False)
async def static_file(name: str, request: Request) -> Response:
    return await PAGE_FILES.serve(name, request.scope)


class InsecureSignInError(AppError):
    status = 403
    title = "Sign-in needs https here"


def _refuse_cookie_over_plain_http(request: Request) -> None:
    """Off loopback the cookie is Secure: over plain http the browser would drop it, and the
    page would loop back to its sign-in ("your session ended"). Say why, and what to do."""
    host = request.url.hostname
    if request.url.scheme == "https" or _is_loopback(host):
        return
    raise InsecureSignInError(
        f"the console was opened over plain http at {str(host)[:100]!r}: off this machine the "
        "browser keeps the sign-in cookie only over https. Start the console with "
        "CDPR_TLS=self_signed (or CDPR_TLS_CERTFILE and CDPR_TLS_KEYFILE) and open its https "
        "address, or sign in on the console's own machine at http://localhost. Scripts can "
        "still send 'Authorization: Bearer <token>'"
    )


def _refuse_foreign_page(request: Request) -> None:
    """A page of another origin may neither sign this browser in (with the attacker's token)
    nor out. Tools send no Origin."""
    if request.headers.get("origin") is not None or "sec-fetch-site" in request.headers:
        require_own_origin(request.url.scheme, request.headers)


@router.post(
    "/login",
    response_model=SessionOut,
    summary="Token -> http-only session cookie",
    responses={
        401: {"model": Problem, "description": "The token is not valid"},
        403: {"model": Problem, "description": "Another origin's page, or plain http off loopback"},
        429: {"model": Problem, "description": "Too many wrong tokens from this address: wait"},
    },
)
def login(body: LoginIn, request: Request, services: ServicesDep) -> JSONResponse:
    _refuse_foreign_page(request)
    _refuse_cookie_over_plain_http(request)
    role = authenticate(
        services,
        throttle(request.app.state, services),
        client_address(request.scope.get("client")),
        body.token,
        "viewer",
    )
    response = JSONResponse({"role": role})
    response.set_cookie(
        COOKIE,
        body.token,
        max_age=COOKIE_MAX_AGE_S,
        path="/",
        httponly=True,
        samesite="strict",
        secure=not _is_loopback(request.url.hostname),
    )
    response.headers["Cache-Control"] = "no-store"
    return response


@router.post("/logout", status_code=204, summary="Forget the session cookie")
def logout(request: Request) -> Response:
    _refuse_foreign_page(request)
    response = Response(status_code=204)
    response.delete_cookie(
        COOKIE,
        path="/",
        httponly=True,
        samesite="strict",
        secure=not _is_loopback(request.url.hostname),
    )
    return response


@router.get("/session", response_model=SessionOut, summary="The role of the caller's token")
def session(role: Viewer) -> SessionOut:
    return SessionOut(role=role)


def _scene(services: Services) -> Any:
    if services.scene is None:
        raise NotFoundError("the 3D scene is not running (CDPR_ENABLE_SCENE is off)")
    return services.scene


@router.get("/scene/", include_in_schema=False)
def scene_page(request: Request, services: ServicesDep, _: Operator) -> Response:
    scene = _scene(services)
    gzipped = "gzip" in request.headers.get("accept-encoding", "")
    headers = dict(NO_CACHE)
    if gzipped:
        headers["Content-Encoding"] = "gzip"
    headers["Vary"] = "Accept-Encoding"
    return Response(scene.client_html(gzipped), media_type="text/html", headers=headers)


@router.get(
    "/scene/state",
    summary="The scene's shared state: draft, preview, clients",
    response_model=SceneState,
    response_model_exclude_unset=True,
    responses={404: {"model": Problem, "description": "The 3D scene is not running"}},
)
def scene_state(services: ServicesDep, _: Viewer) -> dict[str, Any]:
    state: dict[str, Any] = _scene(services).state()
    return state


def _same_origin(websocket: WebSocket) -> bool:
    """A browser always sends Origin on a WebSocket; it must be this console's own."""
    origin = websocket.headers.get("origin")
    if origin is None:
        return True  # not a browser (tools, tests): the cookie or token still decides
    return urlsplit(origin).netloc.lower() == websocket.headers.get("host", "").lower()


def _check_operator(websocket: WebSocket, services: Services) -> tuple[str | None, str]:
    """(None, the signed-in name) when the WebSocket may open the scene, else (why not, "")."""
    if not _same_origin(websocket):
        return "cross-origin WebSocket refused", ""
    try:
        who = services.tokens.require_principal(websocket.cookies.get(COOKIE), "operator")
    except (UnauthorizedError, ForbiddenError) as exc:
        return exc.detail, ""
    return None, who.name


@router.websocket("/scene")
async def scene_socket(websocket: WebSocket) -> None:
    """Proxy the scene client's WebSocket to viser's loopback port, frame by frame."""
    services: Services = websocket.app.state.services
    refusal, name = _check_operator(websocket, services)
    offered = [p for p in websocket.scope.get("subprotocols", []) if p.startswith("viser-v")]
    if refusal is None and not offered:
        refusal = "not a viser client: the viser-v<version> subprotocol is missing"
    if refusal is None and services.scene is None:
        refusal = "the 3D scene is not running"
    if refusal is not None:
        await websocket.close(code=1008, reason=refusal[:120])
        return
    protocol = offered[0]
    scene = services.scene
    assert scene is not None  # refused above when it is not running
    upstream_url = f"ws://127.0.0.1:{scene.port}"
    try:
        upstream = await connect(
            upstream_url,
            # viser's port admits only this key (app/scene/gate.py), and no Origin: sent none
            # ... and who is behind it, for the record of who did what (app/scene/who.py)
            additional_headers={
                **scene.upstream_headers,
                OPERATOR_HEADER: header_value(name),
            },
            subprotocols=[protocol],
            compression=None,
            max_size=UPSTREAM_MAX_BYTES,
            proxy=None,
            open_timeout=5,
            logger=UPSTREAM_LOG,
        )
    except (OSError, InvalidHandshake, TimeoutError):
        await websocket.close(code=1011, reason="the 3D scene did not answer")
        return
    await websocket.accept(subprotocol=protocol)
    async with upstream:
        await _pump(websocket, upstream)


async def _pump(websocket: WebSocket, upstream: Any) -> None:
    async def browser_to_viser() -> None:
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                return
            data = message.get("bytes")
            await upstream.send(data if data is not None else message.get("text", ""))

    async def viser_to_browser() -> None:
        async for data in upstream:
            if isinstance(data, bytes):
                await websocket.send_bytes(data)
            else:
                await websocket.send_text(data)

    # Either side going away is the normal end of a scene session (a closed tab, a dropped
    # network, a stopped scene): each of these errors only says which side went first.
    gone = (asyncio.CancelledError, ConnectionClosed, WebSocketDisconnect, RuntimeError, OSError)
    tasks = [asyncio.create_task(browser_to_viser()), asyncio.create_task(viser_to_browser())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for task in tasks:
            task.cancel()
        for task in tasks:
            with contextlib.suppress(*gone):
                await task
        if websocket.client_state is not WebSocketState.DISCONNECTED:
            with contextlib.suppress(WebSocketDisconnect, RuntimeError, OSError):
                await websocket.close()
