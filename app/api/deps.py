"""Dependencies for the routers: the services, and the caller's role from its bearer token
or the login cookie.

Authentication is here once for every REST route: a throttled address is refused before
its token is looked at (app.api.throttle), a wrong token counts against its address, and
the login cookie only works for an unsafe method when the request comes from the
console's own page (app.api.origin).
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from starlette.datastructures import Headers

from app.api.origin import UNSAFE_METHODS, require_own_origin
from app.api.throttle import FailureThrottle, throttle_of
from app.auth import Principal, UnauthorizedError
from app.services import Services
from app.settings import Role

_bearer = HTTPBearer(auto_error=False, description="A token from CDPR_API_TOKENS or data/api_token")
COOKIE = "cdpr_token"  # the operator page's login cookie
# Never held back by the sign-in throttle: stopping the robot must always work.
ESTOP_PATH = "/api/v1/estop"


# The dependencies are async on purpose: they only read memory, and a plain ``def`` would
# cost each request a round trip through the worker threads per dependency (measured in
# docs/load.md: a third of a cheap GET's CPU, and GIL contention with the realtime loop).
async def get_services(request: Request) -> Services:
    services: Services = request.app.state.services
    return services


ServicesDep = Annotated[Services, Depends(get_services)]
Credentials = Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]


def client_address(scope_client: tuple[str, int] | None) -> str:
    return scope_client[0] if scope_client else "unknown"


def throttle(state: object, services: Services) -> FailureThrottle:
    return throttle_of(state, services.settings.auth_failures_allowed)


def authenticate(
    services: Services,
    guard: FailureThrottle,
    address: str,
    token: str | None,
    role: Role,
    *,
    exempt: bool = False,
) -> Role:
    """The token's role, if it has ``role``; a wrong token counts against ``address``."""
    return authenticate_principal(services, guard, address, token, role, exempt=exempt).role


def authenticate_principal(
    services: Services,
    guard: FailureThrottle,
    address: str,
    token: str | None,
    role: Role,
    *,
    exempt: bool = False,
) -> Principal:
    """The token's principal (role and name), if it has ``role``; as ``authenticate``.

    A missing token is not a guess (a page before sign-in asks /session): it is refused
    but not counted. ``exempt`` (the emergency stop) skips the wait, not the check.
    """
    if not exempt:
        guard.check(address)
    try:
        who = services.tokens.require_principal(token, role)
    except UnauthorizedError:
        if token is not None:
            guard.failed(address)
        raise
    if who.role == "operator":
        guard.forget(address)
    return who


def check_cookie_origin(method: str, scheme: str, headers: Headers) -> None:
    """An unsafe request the cookie authenticates must come from the console's own page."""
    if method.upper() in UNSAFE_METHODS:
        require_own_origin(scheme, headers)


async def _require(
    request: Request, services: Services, credentials: HTTPAuthorizationCredentials | None,
    role: Role,
) -> Principal:  # fmt: skip
    token = credentials.credentials if credentials is not None else request.cookies.get(COOKIE)
    if credentials is None and token is not None:
        check_cookie_origin(request.method, request.url.scheme, request.headers)
    return authenticate_principal(
        services,
        throttle(request.app.state, services),
        client_address(request.scope.get("client")),
        token,
        role,
        exempt=request.url.path == ESTOP_PATH,
    )


async def require_viewer(request: Request, services: ServicesDep, credentials: Credentials) -> Role:
    return (await _require(request, services, credentials, "viewer")).role


async def require_operator(
    request: Request, services: ServicesDep, credentials: Credentials
) -> Role:
    return (await _require(request, services, credentials, "operator")).role


async def viewer_principal(
    request: Request, services: ServicesDep, credentials: Credentials
) -> Principal:
    return await _require(request, services, credentials, "viewer")


async def operator_principal(
    request: Request, services: ServicesDep, credentials: Credentials
) -> Principal:
    return await _require(request, services, credentials, "operator")


Viewer = Annotated[Role, Depends(require_viewer)]
Operator = Annotated[Role, Depends(require_operator)]
# Who a request comes from, for the handlers that record it (a write stores the name).
ViewerWho = Annotated[Principal, Depends(viewer_principal)]
OperatorWho = Annotated[Principal, Depends(operator_principal)]
