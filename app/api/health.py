"""GET /health (no token) and GET /robot."""

from __future__ import annotations

from fastapi import APIRouter

from app.api.deps import ServicesDep, Viewer
from app.api.schemas import Health
from cdpr_core import RobotConfig

VERSION = "0.1.0"
router = APIRouter(tags=["system"])


@router.get("/health", response_model=Health, summary="Liveness (needs no token)")
def health() -> Health:
    return Health(version=VERSION)


@router.get("/robot", response_model=RobotConfig, summary="The robot file in use")
def robot(services: ServicesDep, _: Viewer) -> RobotConfig:
    return services.robot
