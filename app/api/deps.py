"""Dependencies for the routers: the services, and the caller's role from its bearer token."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from app.services import Services
from app.settings import Role

_bearer = HTTPBearer(auto_error=False, description="A token from CDPR_API_TOKENS or data/api_token")


# The dependencies are async on purpose: they only read memory, and a plain ``def`` would
# cost each request a round trip through the worker threads per dependency (measured in
# docs/load.md: a third of a cheap GET's CPU, and GIL contention with the realtime loop).
async def get_services(request: Request) -> Services:
    services: Services = request.app.state.services
    return services


ServicesDep = Annotated[Services, Depends(get_services)]
Credentials = Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]


def _token(request: Request, credentials: HTTPAuthorizationCredentials | None) -> str | None:
    if credentials is not None:
        return credentials.credentials
    return request.cookies.get("cdpr_token")  # the operator page's login cookie


async def require_viewer(request: Request, services: ServicesDep, credentials: Credentials) -> Role:
    return services.tokens.require(_token(request, credentials), "viewer")


async def require_operator(
    request: Request, services: ServicesDep, credentials: Credentials
) -> Role:
    return services.tokens.require(_token(request, credentials), "operator")


Viewer = Annotated[Role, Depends(require_viewer)]
Operator = Annotated[Role, Depends(require_operator)]
