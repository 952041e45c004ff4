"""The gate on viser's port: only the console's own proxy may open it.

viser 1.1.1 listens on a loopback port and accepts any WebSocket that offers its
``viser-v<version>`` subprotocol: a local process, or a page in the operator's browser
(cross-site WebSocket hijacking), could open it and press the panel's Enable, Home or
Dispatch. viser has no hook for its opening handshake, so this module wraps the one call its
``WebsockServer`` makes to listen, ``websockets.asyncio.server.serve`` (viser/infra/_infra.py,
viser 1.1.1), and puts a check in front of viser's own ``process_request``:

- the request must carry ``KEY_HEADER`` with the key of a running scene: a secret made at
  each start (``new_key``) that only the proxy (app/api/pages.py) knows and sends;
- it must carry no ``Origin``: browsers always send one on a WebSocket, the proxy never does.

Anything else gets ``403`` before a WebSocket exists, so the scene sends it nothing and reads
nothing of it. Only servers whose handler is viser's are wrapped. ``verify_refuses`` probes a
started port and raises if a keyless client got through (say, a new viser listens another
way), so the scene fails to start loudly instead of running open.
"""

from __future__ import annotations

import hmac
import http
import logging
import secrets
import threading
from collections.abc import Callable
from typing import Any

import websockets.asyncio.server as ws_server
from websockets.datastructures import Headers
from websockets.exceptions import InvalidStatus
from websockets.http11 import Request, Response
from websockets.sync.client import connect

log = logging.getLogger("cdpr.scene")
# viser's port's own websockets logger: at debug, websockets logs every handshake header, the
# key among them; held at INFO so no log level setting can write the key out.
PORT_LOG = logging.getLogger("cdpr.scene.port")
PORT_LOG.setLevel(logging.INFO)

KEY_HEADER = "X-Cdpr-Scene-Key"
PROBE_HEADER = "X-Cdpr-Scene-Probe"  # the start-up self-check, logged quietly
VISER_HANDLER_MODULE = "viser.infra._infra"  # where viser 1.1.1 defines its ws_handler
PROBE_TIMEOUT_S = 5.0

_keys: set[str] = set()
_lock = threading.Lock()

ProcessRequest = Callable[[ws_server.ServerConnection, Request], Any]


def new_key() -> str:
    """A fresh unguessable key that viser's port will admit, until ``forget``."""
    install()
    key = secrets.token_urlsafe(32)
    with _lock:
        _keys.add(key)
    return key


def forget(key: str) -> None:
    with _lock:
        _keys.discard(key)


def refusal(headers: Headers) -> str | None:
    """None when a handshake with these headers came through the proxy, else why not."""
    if "Origin" in headers:
        return "a browser may not open the scene's port: go through the console's /scene"
    offered = headers.get(KEY_HEADER)
    if offered is None:
        return f"the {KEY_HEADER} header is missing: go through the console's /scene"
    with _lock:
        known = list(_keys)
    # compare_digest against each key: the time taken says nothing about any of them
    if not any(hmac.compare_digest(offered.encode(), key.encode()) for key in known):
        return f"the {KEY_HEADER} header is not this console's"
    return None


def _gated(viser_process_request: ProcessRequest | None) -> ProcessRequest:
    def process_request(connection: ws_server.ServerConnection, request: Request) -> Any:
        why = refusal(request.headers)
        if why is not None:
            level = logging.INFO if PROBE_HEADER in request.headers else logging.WARNING
            log.log(level, "scene port: refused a connection from %s: %s", _peer(connection), why)
            response: Response = connection.respond(http.HTTPStatus.FORBIDDEN, why + "\n")
            return response
        if viser_process_request is None:
            return None
        return viser_process_request(connection, request)

    return process_request


def _peer(connection: ws_server.ServerConnection) -> str:
    try:
        host, port = connection.remote_address[:2]
    except (TypeError, ValueError, OSError):
        return "an unknown peer"
    return f"{host}:{port}"


class _GatedServe(ws_server.serve):
    """``serve`` that gates viser's servers and leaves every other caller's alone."""

    def __init__(self, handler: Any, *args: Any, **kwargs: Any) -> None:
        if getattr(handler, "__module__", None) == VISER_HANDLER_MODULE:
            kwargs["process_request"] = _gated(kwargs.get("process_request"))
            kwargs.setdefault("logger", PORT_LOG)
        super().__init__(handler, *args, **kwargs)


def install() -> None:
    """Put the gate in place (idempotent); must run before viser starts listening."""
    with _lock:
        if not issubclass(ws_server.serve, _GatedServe):
            ws_server.serve = _GatedServe  # type: ignore[misc]


def verify_refuses(port: int) -> None:
    """Raise RuntimeError unless viser's ``port`` refuses a client without the key."""
    import viser

    try:
        with connect(
            f"ws://127.0.0.1:{port}",
            subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
            additional_headers={PROBE_HEADER: "1"},
            open_timeout=PROBE_TIMEOUT_S,
            proxy=None,
        ):
            pass
    except InvalidStatus as exc:
        if exc.response.status_code == http.HTTPStatus.FORBIDDEN:
            return
        raise RuntimeError(
            f"viser's port {port} answered a keyless client with "
            f"{exc.response.status_code}, not 403: check app/scene/gate.py against "
            f"viser {viser.__version__}"
        ) from exc
    raise RuntimeError(
        f"viser's port {port} admitted a client without the proxy's key: the gate in "
        f"app/scene/gate.py does not fit viser {viser.__version__}; the scene stays off"
    )
