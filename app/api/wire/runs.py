"""Answers about a run that services build as dicts: its events, telemetry pages,
captures and inspection report."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field

from app.api.schemas import RunOut
from app.api.wire.base import WireOut


class RunEvent(WireOut):
    """One entry of a run's record: a state change, fault, capture or drive message."""

    seq: int = Field(description="Position in the run's record, from 1")
    at: str = Field(description="ISO 8601 UTC")
    t_s: float | None = Field(description="Run time, s (None: before the run started)")
    kind: str = Field(description="state, fault, capture, info, drive, ...")
    message: str = Field(description="What happened, in words")
    data: dict[str, Any] = Field(description="The event's figures, by kind")


class RunEvents(WireOut):
    """A run's events, oldest first."""

    run_id: str
    events: list[RunEvent]


class TelemetrySample(WireOut):
    """One measured sample of a run (about 50 Hz)."""

    t_s: float = Field(description="Run time, s")
    phase: str = Field(description="approach, mission, stop, ...")
    sample: int | None = Field(description="The plan's sample index (None: not in the plan)")
    drive_state: str | None = Field(description="CiA 402 state of the drive")
    x_mm: float | None = None
    y_mm: float | None = None
    target_x_mm: float | None = None
    target_y_mm: float | None = None
    l1_mm: float | None = None
    l2_mm: float | None = None
    l3_mm: float | None = None
    l4_mm: float | None = None
    l2_setpoint_mm: float | None = None
    l3_setpoint_mm: float | None = None
    t2_n: float | None = None
    t3_n: float | None = None
    following_error_l2_mm: float | None = None
    following_error_l3_mm: float | None = None


class TelemetryPage(WireOut):
    """A page of a run's telemetry; ``next_cursor`` until the last page."""

    run_id: str
    samples: list[TelemetrySample]
    next_cursor: str | None = Field(description="Cursor of the next page (None: the last)")
    decimated_hz: float | None = Field(
        description="Rate the old part of the run was thinned to, Hz (None: full rate)"
    )


class Capture(WireOut):
    """The camera's picture at one dwell: state, image links and its quality (the pose,
    footprint and exposure figures come beside these)."""

    waypoint: int = Field(description="The waypoint's index in the mission (0 first)")
    state: str = Field(description="pending, stored or failed")
    at: str | None = Field(description="ISO 8601 UTC")
    image: str | None = Field(description="The PNG's content name (None: no picture)")
    image_present: bool
    image_note: str = Field(description="Why there is no picture, in words ('' when there is)")
    url: str | None
    thumbnail_url: str | None
    sharp: bool | None
    blur_px: float | None
    sharpness: float | None


class CaptureList(WireOut):
    """A run's captures, by waypoint."""

    run_id: str
    captures: list[Capture]


class ReportDefect(WireOut):
    """One defect of the report: where it is in both forms, where the camera got, when."""

    waypoint: int
    label: str
    target_mm: list[float] = Field(description="Frame x, y of the defect, mm")
    x_mm: float | None = None
    y_mm: float | None = None
    wall: str | None = None
    tube: int | None = None
    across_mm: float | None = None
    elevation_mm: float | None = None
    dwell_s: float
    status: Literal["missed", "captured", "no position", "no picture"]
    reached_mm: list[float] | None = Field(description="Measured x, y at the capture, mm")
    error_mm: float | None
    captured_at: str | None = Field(description="ISO 8601 UTC")
    t_s: float | None
    capture: Capture | None = None
    finding: dict[str, Any] | None = None
    previous_finding: dict[str, Any] | None = None
    captured_in_run: str | None = Field(
        None, description="The run that captured it: this one or a continuation"
    )
    settle_s: float | None = Field(
        None, description="Arrival to the picture, s (None without a camera picture)"
    )
    settled: bool | None = Field(
        None, description="Whether the platform was still when the picture was taken"
    )


class ReportStation(WireOut):
    """Where the frame stood for the run."""

    wall: str
    frame_origin_u_mm: float
    frame_origin_elevation_mm: float


class Continuation(WireOut):
    """Whether the run can be continued over the defects it left."""

    n_left: int
    n_defects: int
    possible: bool
    why_not: str | None


class RunReport(WireOut):
    """The inspection report of a run."""

    run: RunOut
    plan_id: str
    mission_name: str
    duration_planned_s: float | None
    station: ReportStation | None
    defects: list[ReportDefect]
    n_defects: int
    n_captured: int
    max_capture_error_mm: float | None
    mean_capture_error_mm: float | None
    max_path_error_mm: float | None
    faults: list[dict[str, Any]]
    last_position_mm: list[float] | None
    continues: str | None = None
    continued_by: str | None = None
    continuation: Continuation | None = None
    work_order: str | None = None
    started_by: str | None = None
    plant: str | None = None
