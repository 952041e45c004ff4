"""GET /health (no token) and GET /robot."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from app.api.deps import ServicesDep, Viewer
from app.api.schemas import Health

VERSION = "0.1.0"
router = APIRouter(tags=["system"])


@router.get("/health", response_model=Health, summary="Liveness (needs no token)")
def health() -> Health:
    return Health(version=VERSION)


@router.get("/robot", summary="The robot file in use")
def robot(services: ServicesDep, _: Viewer) -> dict[str, Any]:
    return services.robot.model_dump()
