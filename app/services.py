"""The services one console process runs, built in ``create_app`` and handed to routers."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from app.auth import TokenRegistry
from app.drive.protocol import Drive
from app.findings.service import FindingService
from app.idempotency import IdempotencyStore
from app.missions import MissionStore
from app.plans import PlanService
from app.plant import PlantService
from app.runs.captures import CaptureJobs
from app.runs.dispatcher import Dispatcher
from app.runs.store import RunStore
from app.settings import Settings
from cdpr_core import RobotConfig

if TYPE_CHECKING:  # viser is imported only when the scene is on (app/main.py)
    from app.scene import Scene


@dataclass
class Services:
    settings: Settings
    robot: RobotConfig
    tokens: TokenRegistry
    missions: MissionStore
    plans: PlanService
    plant: PlantService
    runs: RunStore
    # What app/drive/build.py makes; injected faults go through app.drive's FaultInjector.
    drive: Drive
    dispatcher: Dispatcher
    idempotency: IdempotencyStore
    findings: FindingService  # findings, their audit, and who did what
    captures: CaptureJobs | None = None  # None: the camera is off
    scene: Scene | None = None  # None: the 3D scene is off (or not started yet)
