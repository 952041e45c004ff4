"""Only the console's own page may use the login cookie to change anything.

A page on another port of the same host is the same *site*, so ``SameSite=Strict`` still
sends it the cookie: a ``no-cors`` POST from ``http://127.0.0.1:<other port>`` disabled
the drive. Browsers say where a request comes from (``Origin`` on every POST and every
WebSocket, ``Sec-Fetch-Site`` on modern ones), so a request that the cookie authenticates
must be an unsafe one from this origin, or it is refused. A missing Origin is refused too:
a browser always sends it there, and a tool has no business with the cookie (it sends
``Authorization: Bearer``, which a page of another origin cannot make a browser send).
"""

from __future__ import annotations

from starlette.datastructures import Headers

from app.errors import ForbiddenError

UNSAFE_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})
_HTTP_SCHEME = {"ws": "http", "wss": "https"}
_PREFIX = "a request authenticated by the login cookie must come from the console's own page"
_INSTEAD = "; other clients send 'Authorization: Bearer <token>' instead"


def own_origin(scheme: str, headers: Headers) -> str:
    """``scheme://host[:port]`` of the console as this request addressed it."""
    return f"{_HTTP_SCHEME.get(scheme, scheme)}://{headers.get('host', '')}".lower()


def foreign_origin_reason(scheme: str, headers: Headers) -> str | None:
    """Why a cookie-authenticated request is not from the console's own page, or None."""
    own = own_origin(scheme, headers)
    site = headers.get("sec-fetch-site")
    if site is not None and site.lower() != "same-origin":
        return f"{_PREFIX} ({own}); the browser says this one is {site!r}{_INSTEAD}"
    origin = headers.get("origin")
    if origin is None:
        return f"{_PREFIX} ({own}); this one has no Origin header{_INSTEAD}"
    if origin.lower().rstrip("/") != own:
        return f"{_PREFIX} ({own}); this one came from {origin[:100]!r}{_INSTEAD}"
    return None


def require_own_origin(scheme: str, headers: Headers) -> None:
    reason = foreign_origin_reason(scheme, headers)
    if reason is not None:
        raise ForbiddenError(reason)
