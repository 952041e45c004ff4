"""Who is behind a scene client: the signed-in name, for the record of who did what.

The browser reaches viser only through the console's proxy (app/api/pages.py), which has
checked the session cookie and sends the principal's name upstream in ``OPERATOR_HEADER``
beside the scene's key; viser's port admits nothing else (app/scene/gate.py), so the
header cannot be forged by a browser. viser keeps each client's WebSocket connection (its
handshake request included) in ``_websock_server._live_connections``, as its own
ClientHandle does; a viser without it gives ``UNKNOWN`` rather than failing the action.
"""

from __future__ import annotations

from typing import Any
from urllib.parse import quote, unquote

OPERATOR_HEADER = "X-Cdpr-Operator"
UNKNOWN = "an operator in the 3D scene (name unknown)"


def header_value(name: str) -> str:
    """The name as a header value: percent-encoded, since names may be any Unicode."""
    return quote(name, safe="")


def operator_of(server: Any, client: Any) -> str:
    """The signed-in name behind ``client`` (a viser ClientHandle) on ``server``."""
    try:
        connection = server._websock_server._live_connections[client.client_id]
        raw = connection.request.headers.get(OPERATOR_HEADER)
    except (AttributeError, KeyError, TypeError):
        return UNKNOWN
    return unquote(raw) if raw else UNKNOWN
