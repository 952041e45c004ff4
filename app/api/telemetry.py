"""Live telemetry over a WebSocket: drive state, position, cables, tensions, run progress."""

from __future__ import annotations

import asyncio
import contextlib
import time

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from app.api.deps import COOKIE, authenticate, client_address, throttle
from app.api.drive_models import TelemetryFrame
from app.api.origin import require_own_origin
from app.api.throttle import TooManyFailuresError
from app.auth import UnauthorizedError
from app.errors import ForbiddenError
from app.services import Services

router = APIRouter(tags=["telemetry"])
FRAME_PERIOD_S = 1 / 25  # 25 Hz: above the 20 Hz the scene and MES clients need


class _Frames:
    """One snapshot per half frame period, serialised once, for every subscriber.

    ``Dispatcher.snapshot`` takes the dispatcher's and the drive's locks, which the realtime
    loop holds while it ticks, and it runs on the event loop: taken once for all subscribers
    instead of once per subscriber and frame, it blocks the loop a tenth as often and costs a
    tenth of the CPU. A frame is at most half a period (20 ms) older than its ``sent_at_s``.
    """

    def __init__(self) -> None:
        self._taken_at_s = -1.0
        self._body = ""

    def text(self, services: Services) -> str:
        now = time.monotonic()
        if now - self._taken_at_s >= FRAME_PERIOD_S / 2:
            # The typed snapshot becomes JSON here, at the socket (app/api/drive_models.py).
            body = TelemetryFrame.of(services.dispatcher.snapshot()).model_dump_json()
            self._body = body[:-1]  # the frame is a JSON object: without its closing brace
            self._taken_at_s = now
        return f'{self._body},"sent_at_s":{time.time()!r}}}'


def _frames(websocket: WebSocket) -> _Frames:
    state = websocket.app.state
    if getattr(state, "telemetry_frames", None) is None:
        state.telemetry_frames = _Frames()
    frames: _Frames = state.telemetry_frames
    return frames


def _credential(websocket: WebSocket) -> tuple[str | None, bool]:
    """The token, and whether it is the login cookie's."""
    header = websocket.headers.get("authorization", "")
    if header.lower().startswith("bearer "):
        return header[7:].strip(), False
    # Browsers cannot set headers on a WebSocket: accept the query or the login cookie.
    query = websocket.query_params.get("token")
    if query:
        return query, False
    cookie = websocket.cookies.get(COOKIE)
    return cookie, cookie is not None


def _refusal(websocket: WebSocket, services: Services) -> str | None:
    """None when the socket may open, else why not."""
    token, from_cookie = _credential(websocket)
    try:
        if from_cookie:  # a page of another origin gets the cookie sent with its WebSocket
            require_own_origin(websocket.url.scheme, websocket.headers)
        authenticate(
            services,
            throttle(websocket.app.state, services),
            client_address(websocket.scope.get("client")),
            token,
            "viewer",
        )
    except (UnauthorizedError, ForbiddenError, TooManyFailuresError) as exc:
        return exc.detail
    return None


@router.websocket("/telemetry")
async def telemetry(websocket: WebSocket) -> None:
    """Frames of JSON at 25 Hz; authenticate with a Bearer header, ?token= or the cookie
    (the cookie from the console's own page only)."""
    services: Services = websocket.app.state.services
    refusal = _refusal(websocket, services)
    if refusal is not None:
        await websocket.close(code=1008, reason=refusal[:120])
        return
    await websocket.accept()
    frames = _frames(websocket)
    next_at = time.monotonic()
    try:
        while True:
            await websocket.send_text(frames.text(services))
            next_at += FRAME_PERIOD_S
            await asyncio.sleep(max(0.0, next_at - time.monotonic()))
    except (WebSocketDisconnect, RuntimeError, ConnectionError):
        with contextlib.suppress(RuntimeError):
            await websocket.close()
