"""GET /scene/state: the 3D scene's shared state, for the page and for tests."""

from __future__ import annotations

from typing import Any

from pydantic import Field

from app.api.wire.base import WireOut


class SceneWaypoint(WireOut):
    label: str | None
    x_mm: float
    y_mm: float
    dwell_s: float | None


class SceneProfile(WireOut):
    kind: str
    v_max_mm_s: float | None
    a_max_mm_s2: float | None
    j_max_mm_s3: float | None
    platform_limits: bool | None


class SceneDraft(WireOut):
    """The mission being edited in the scene (shared by every operator)."""

    name: str
    waypoints: list[SceneWaypoint]
    profile: SceneProfile
    dwell_default_s: float
    can_undo: bool
    can_redo: bool


class ScenePreview(WireOut):
    """The plan shown, and whether exactly it may be dispatched."""

    plan_id: str
    source: str
    feasible: bool
    duration_s: float
    dispatchable: bool
    violations: list[str]


class SceneAnimation(WireOut):
    t_s: float
    duration_s: float
    playing: bool
    speed: float


class SceneLive(WireOut):
    """What the scene shows of the drive and the run now."""

    drive_state: str
    homed: bool
    position_mm: list[float] | None
    cable_length_mm: list[float] | None
    tension_n: list[float] | None
    fault: str | None
    run_id: str | None
    run_state: str | None
    progress: float | None
    mission_name: str | None
    plan_id: str | None
    t_s: float | None
    run_created_at: str | None
    run_stopping: bool
    estop_latched_at: str | None
    phase: str | None


class SceneCamera(WireOut):
    """One browser's camera in the scene."""

    client_id: int
    position: list[float]
    look_at: list[float]
    fov_rad: float
    image_width: int
    image_height: int


class SceneMessage(WireOut):
    title: str
    body: str
    color: str


class SceneState(WireOut):
    """The scene's shared state: draft, preview, animation, live view, who is in it."""

    draft: SceneDraft
    selected: int | None = Field(description="The selected waypoint's index")
    preview: ScenePreview | None
    animation: SceneAnimation
    live: SceneLive
    home_camera: dict[str, Any] | None
    clients: list[SceneCamera]
    operators: list[str] = Field(description="The signed-in names behind the clients")
    told_everyone: list[SceneMessage]
    told: list[SceneMessage]
    message: SceneMessage | None = Field(description="What the message line says now")
    replay: str | None = Field(description="The label of the run being replayed")
    dispatch_blocked: str | None = Field(description="Why the preview cannot be dispatched")
    measured_points: int
    replayed_points: int
    wall_labels: dict[str, Any] | None
