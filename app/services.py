"""The services one console process runs, built in ``create_app`` and handed to routers."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from app.auth import TokenRegistry
from app.missions import MissionStore
from app.plans import PlanService
from app.plant import PlantService
from app.settings import Settings
from cdpr_core import RobotConfig


@dataclass
class Services:
    settings: Settings
    robot: RobotConfig
    tokens: TokenRegistry
    missions: MissionStore
    plans: PlanService
    plant: PlantService
    runs: Any = None  # app.runs.store.RunStore
    drive: Any = None  # app.drive.protocol.Drive (the simulator here)
    dispatcher: Any = None  # app.runs.dispatcher.Dispatcher
    idempotency: Any = None  # app.idempotency.IdempotencyStore
    scene: Any = None  # app.scene (the viser scene), when enabled
    captures: Any = None  # app.runs.captures.CaptureJobs, when the camera is enabled
    findings: Any = None  # app.findings.service.FindingService (also who did what)
