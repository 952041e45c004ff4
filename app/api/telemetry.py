"""Live telemetry over a WebSocket: drive state, position, cables, tensions, run progress."""

from __future__ import annotations

import asyncio
import contextlib
import json
import time

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from app.auth import UnauthorizedError
from app.errors import ForbiddenError
from app.services import Services

router = APIRouter(tags=["telemetry"])
FRAME_PERIOD_S = 1 / 25  # 25 Hz: above the 20 Hz the scene and MES clients need


def _token(websocket: WebSocket) -> str | None:
    header = websocket.headers.get("authorization", "")
    if header.lower().startswith("bearer "):
        return header[7:].strip()
    # Browsers cannot set headers on a WebSocket: accept the query or the login cookie.
    return websocket.query_params.get("token") or websocket.cookies.get("cdpr_token")


@router.websocket("/telemetry")
async def telemetry(websocket: WebSocket) -> None:
    """Frames of JSON at 25 Hz; authenticate with a Bearer header, ?token= or the cookie."""
    services: Services = websocket.app.state.services
    try:
        services.tokens.require(_token(websocket), "viewer")
    except (UnauthorizedError, ForbiddenError) as exc:
        await websocket.close(code=1008, reason=exc.detail[:120])
        return
    await websocket.accept()
    next_at = time.monotonic()
    try:
        while True:
            frame = services.dispatcher.snapshot()
            frame["sent_at_s"] = time.time()
            await websocket.send_text(json.dumps(frame))
            next_at += FRAME_PERIOD_S
            await asyncio.sleep(max(0.0, next_at - time.monotonic()))
    except (WebSocketDisconnect, RuntimeError, ConnectionError):
        with contextlib.suppress(RuntimeError):
            await websocket.close()
