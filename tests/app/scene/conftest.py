"""Fixtures for the scene: services on temporary folders built with a fake dispatcher and drive,
a started Scene on a free loopback port, and a stand-in for a viser client."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from app.drive import DriveState, DriveTelemetry, Fault, FaultCode, Motion
from app.drive.status_words import drive_status
from app.errors import ConflictError, NotFoundError
from app.main import build_services
from app.runs.models import RunInfo, RunState
from app.runs.snapshot import Cadence, Snapshot
from app.services import Services
from app.settings import Settings

ROOT = Path(__file__).resolve().parents[3]


@dataclass
class Note:
    title: str
    body: str
    color: str | None


@dataclass
class FakeClient:
    """What the scene needs of a viser ClientHandle: notifications (and a camera).

    ``notes`` are what the scene told in its message line since the client was made (the
    panel is shared, so every operator reads them); ``popups`` its notifications."""

    scene: Any = None
    popups: list[Note] = field(default_factory=list)
    seen: int = 0

    def add_notification(self, title: str, body: str, **kwargs: Any) -> None:
        self.popups.append(Note(title, body, kwargs.get("color")))

    @property
    def notes(self) -> list[Note]:
        if self.scene is None:
            return []
        told = self.scene.state()["told"][self.seen :]
        return [Note(t["title"], t["body"], t["color"]) for t in told]

    @property
    def last(self) -> Note:
        return self.notes[-1]


@dataclass(frozen=True)
class FakeRun:
    run_id: str
    plan_id: str
    mission_name: str
    state: str = "queued"
    progress: float = 0.0
    reason: str | None = None

    @property
    def active(self) -> bool:
        return self.state in ("queued", "running", "paused")


class FakeDrive:
    def __init__(self) -> None:
        self.calls: list[str] = []

    def enable(self) -> None:
        self.calls.append("enable")

    def home(self) -> None:
        self.calls.append("home")

    def fault_reset(self) -> None:
        self.calls.append("fault_reset")

    def quick_stop(self, reason: str = "") -> None:
        self.calls.append("quick_stop")

    def telemetry(self) -> DriveTelemetry:
        return telemetry_of({"state": "operation_enabled", "x_mm": 1000.0, "y_mm": 1000.0})


def telemetry_of(drive: dict[str, Any]) -> DriveTelemetry:
    """A drive's telemetry with the fields a test names (``state``, ``homed``, ``x_mm``,
    ``y_mm``, ``fault`` in words, ...) and quiet values for the rest."""
    x, y = drive.get("x_mm"), drive.get("y_mm")
    position = None if x is None or y is None else (float(x), float(y))
    words = drive.get("fault")
    return DriveTelemetry(
        t_s=float(drive.get("t_s", 0.0)),
        state=DriveState(drive.get("state", "switch_on_disabled")),
        homed=bool(drive.get("homed", False)),
        at_rest=bool(drive.get("at_rest", True)),
        motion=Motion(drive.get("motion", "hold")),
        control_rate_hz=1000.0,
        quick_stop_decel_mm_s2=600.0,
        setpoint_mm=(1077.0, 1077.0),
        cable_length_mm=tuple(drive.get("cable_length_mm", (1280.6, 1077.0, 1077.0, 1280.6))),
        cable_speed_mm_s=(0.0, 0.0),
        following_error_mm=(0.0, 0.0),
        tension_n=tuple(drive.get("tension_n", (30.0, 30.0))),
        position_mm=position,
        drive_position_mm=tuple(drive.get("drive_position_mm", position or (1000.0, 1000.0))),
        reference_position_mm=position,
        buffered_setpoints=0,
        setpoints_received=0,
        fault=None if words is None else Fault(FaultCode.FOLLOWING_ERROR, str(words), 0.0),
        stop_reason=None,
    )


def snapshot_of(value: dict[str, Any]) -> Snapshot:
    """The dispatcher's typed snapshot from a test's few fields: ``drive`` (see
    ``telemetry_of``), ``run`` (``run_id``, ``state``, ``progress``, ``mission_name``, ...)
    and ``estop_latched_at``."""
    telemetry = telemetry_of(value.get("drive") or {})
    run = value.get("run")
    info = None
    if run is not None:
        info = RunInfo(
            run_id=run["run_id"],
            plan_id=run.get("plan_id", "p1"),
            mission_name=run.get("mission_name", "m"),
            state=RunState(run.get("state", "running")),
            progress=float(run.get("progress", 0.0)),
            created_at=run.get("created_at", "2026-12-18T10:00:00.000+00:00"),
            started_at=None,
            ended_at=None,
            reason=None,
            stopping=bool(run.get("stopping", False)),
        )
    latched = value.get("estop_latched_at")
    return Snapshot(
        at="2026-12-18T10:00:00.000+00:00",
        drive=telemetry,
        run=info,
        cadence=Cadence(0, 0, 0.0, 0, 0.0, 0.02, 0.1),
        estop_latched_at=latched,
        status=drive_status(telemetry, latched),
    )


class FakeDispatcher:
    """Records what it is asked; one run at a time, like the real one."""

    def __init__(self) -> None:
        self.dispatched: list[Any] = []
        self.estops = 0
        self.commands: list[tuple[str, str]] = []
        self.run: FakeRun | None = None
        self.snapshot_value: dict[str, Any] = {"drive": {"state": "switch_on_disabled"}}
        self.estop_latched_at: str | None = None
        self.lock = threading.Lock()

    def dispatch(self, plan: Any, move_to_start: bool = True) -> FakeRun:
        if self.run is not None and self.run.active:
            raise ConflictError(f"run {self.run.run_id} is {self.run.state}: one run at a time")
        self.dispatched.append(plan)
        self.run = FakeRun(f"run{len(self.dispatched)}", plan.plan_id, plan.mission.name)
        return self.run

    def current_run(self) -> FakeRun | None:
        return self.run if self.run is not None and self.run.active else None

    def get_run(self, run_id: str) -> FakeRun:
        if self.run is None or self.run.run_id != run_id:
            raise NotFoundError(f"no run {run_id}")
        return self.run

    def _command(self, name: str, run_id: str) -> FakeRun:
        self.commands.append((name, run_id))
        assert self.run is not None
        return self.run

    def pause(self, run_id: str) -> FakeRun:
        return self._command("pause", run_id)

    def resume(self, run_id: str) -> FakeRun:
        return self._command("resume", run_id)

    def abort(self, run_id: str) -> FakeRun:
        return self._command("abort", run_id)

    def emergency_stop(self) -> None:
        self.estops += 1

    # The drive's commands: the scene sends them here, so the run rules hold there too.
    def enable(self) -> None:
        self.commands.append(("enable", ""))

    def home(self) -> None:
        self.commands.append(("home", ""))

    def fault_reset(self) -> None:
        self.commands.append(("fault_reset", ""))
        self.estop_latched_at = None

    def list_runs(self, limit: int = 50, offset: int = 0) -> list[FakeRun]:
        return [] if self.run is None else [self.run]

    def events(self, run_id: str) -> list[dict[str, Any]]:
        return [{"t_s": 0.0, "kind": "state", "message": "queued"}]

    def telemetry(self, run_id: str) -> list[dict[str, Any]]:
        return [
            {"t_s": 10.0 + 0.1 * i, "x_mm": 1000.0 + i, "y_mm": 800.0, "phase": "mission"}
            for i in range(20)
        ]

    def snapshot(self) -> Snapshot:
        return snapshot_of(self.snapshot_value)


@pytest.fixture
def settings_overrides() -> dict[str, Any]:
    return {"enable_scene": True}


@pytest.fixture
def services(settings: Settings) -> Services:
    # The stand-ins go in at the build, so every service holds them (the findings' too).
    return build_services(settings, drive=FakeDrive(), dispatcher=FakeDispatcher())


@pytest.fixture
def scene(services: Services) -> Iterator[Any]:
    from app.scene import Scene

    started = Scene(services)
    started.start()
    services.scene = started
    try:
        yield started
    finally:
        started.stop()


@pytest.fixture
def client(request: pytest.FixtureRequest) -> FakeClient:
    """A client; with the ``scene`` fixture, one that reads the scene's message line."""
    if "scene" not in request.fixturenames:
        return FakeClient()
    scene = request.getfixturevalue("scene")
    return FakeClient(scene=scene, seen=len(scene.state()["told"]))
