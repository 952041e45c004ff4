"""The console's services that the scene uses: what ``Scene`` is given (the console's
``Services`` has these and more; the scene never reads tokens or idempotency keys)."""

from __future__ import annotations

from typing import Protocol

from app.drive.protocol import Drive
from app.findings.service import FindingService
from app.missions import MissionStore
from app.plans import PlanService
from app.plant import PlantService
from app.runs.captures import CaptureJobs
from app.runs.dispatcher import Dispatcher
from app.runs.store import RunStore
from app.settings import Settings
from cdpr_core import RobotConfig


class SceneServices(Protocol):
    """Read-only attributes, so that the console's ``Services`` (whose drive is a concrete
    drive, not the protocol) satisfies this."""

    @property
    def settings(self) -> Settings: ...
    @property
    def robot(self) -> RobotConfig: ...
    @property
    def missions(self) -> MissionStore: ...
    @property
    def plans(self) -> PlanService: ...
    @property
    def plant(self) -> PlantService: ...
    @property
    def runs(self) -> RunStore: ...
    @property
    def drive(self) -> Drive: ...
    @property
    def dispatcher(self) -> Dispatcher: ...
    @property
    def findings(self) -> FindingService: ...
    @property
    def captures(self) -> CaptureJobs | None: ...
