"""Wire models of the REST API: one per use, with units in names and examples."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from cdpr_core import Mission

PAPER_EXAMPLE: dict[str, Any] = json.loads(
    (Path(__file__).resolve().parents[2] / "missions" / "paper_example.json").read_text()
)

FaultKind = Literal[
    "following_error",
    "slack_cable",
    "overload",
    "sensor_dropout",
    "sensor_jump",
    "stalled_feeder",
    "power_loss",
]


class Problem(BaseModel):
    """An error, as application/problem+json (RFC 9457)."""

    type: str = Field("about:blank", description="Problem type URI")
    title: str = Field(description="Short summary of the kind of problem")
    status: int = Field(description="HTTP status code")
    detail: str = Field(description="What went wrong, in words")
    errors: list[dict[str, str]] | None = Field(
        None, description="Each bad field: {'field': dotted path, 'reason': words}"
    )
    violations: list[dict[str, Any]] | None = Field(
        None, description="For an infeasible mission: every broken limit with its segment and time"
    )


class MissionOut(BaseModel):
    """A stored mission with its version (also sent as the ETag header)."""

    name: str = Field(description="Mission name, also its file name without .json")
    version: str = Field(description="Content hash of the file; send it in If-Match to change it")
    modified_at: str = Field(description="Last write, ISO 8601 UTC")
    mission: Mission | None = Field(description="The mission, or null when the file is invalid")
    error: str | None = Field(None, description="Why the file is not a valid mission, if it is not")


class MissionList(BaseModel):
    missions: list[MissionOut] = Field(description="Every mission file, sorted by name")


class PlanRequest(BaseModel):
    """Plan an inline mission, or a stored one by name: exactly one of the two."""

    model_config = ConfigDict(
        extra="forbid", json_schema_extra={"examples": [{"mission": PAPER_EXAMPLE}]}
    )

    mission: Mission | None = Field(None, description="An inline mission document")
    mission_name: str | None = Field(
        None, description="The name of a stored mission", max_length=64
    )

    @model_validator(mode="after")
    def _exactly_one(self) -> PlanRequest:
        if (self.mission is None) == (self.mission_name is None):
            raise ValueError("give exactly one of 'mission' and 'mission_name'")
        return self


class SegmentOut(BaseModel):
    index: int = Field(description="Segment index, 0-based")
    start_mm: list[float] = Field(description="Start waypoint (x, y), mm")
    end_mm: list[float] = Field(description="End waypoint (x, y), mm")
    length_mm: float = Field(description="Straight-line length, mm")
    start_time_s: float = Field(description="Time the segment starts moving, s from plan start")
    duration_s: float = Field(description="Motion time, whole control cycles, s")
    peak_speed_mm_s: float = Field(description="Highest platform speed on the segment, mm/s")
    accel_mm_s2: float = Field(description="Highest platform acceleration on the segment, mm/s^2")
    limited_by: list[str] = Field(
        default_factory=list, description="For time-optimal profiles: which limit binds when"
    )


class PlanOut(BaseModel):
    """A checked plan. Dispatch it by plan_id: the drive runs exactly these samples."""

    plan_id: str = Field(description="Content hash of mission and robot: same inputs, same id")
    mission_name: str = Field(description="Name of the planned mission")
    duration_s: float = Field(description="Total time including dwell, s")
    n_samples: int = Field(description="Samples, one per control cycle")
    control_rate_hz: float = Field(description="Drive control rate, Hz")
    summary: dict[str, Any] = Field(
        description="Peaks and margins: peak_cable_speed_mm_s, peak_cable_accel_mm_s2, "
        "tension_min_n, tension_max_n, lowest_tension_margin_n, path_length_mm, ..."
    )
    segments: list[SegmentOut] = Field(description="Per-segment data")
    warnings: list[str] = Field(description="Things the planner changed or noticed, in words")


class SamplesOut(BaseModel):
    plan_id: str
    rate_hz: float = Field(description="Effective sample rate after decimation, Hz")
    n_samples: int
    columns: list[str] = Field(description="Column names with units")
    data: dict[str, list[float]] = Field(description="One list per column")


class RunCreate(BaseModel):
    """Dispatch a previewed plan to the drive."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={"examples": [{"plan_id": "5164e586a4a7287201609e9c7a67854a"}]},
    )

    plan_id: str = Field(min_length=1, max_length=64, description="The plan_id from POST /plans")
    move_to_start: bool = Field(
        True,
        description="Plan, check and run an approach from the current position first; "
        "false refuses when the platform is not at the mission's start",
    )


class FaultIn(BaseModel):
    """A fault to inject into the simulated drive."""

    model_config = ConfigDict(
        extra="forbid", json_schema_extra={"examples": [{"kind": "slack_cable"}]}
    )

    kind: FaultKind = Field(description="Which fault the simulator should produce")


class Health(BaseModel):
    status: Literal["ok"] = "ok"
    version: str = Field(description="Console version")


class RunOut(BaseModel):
    """A run of a plan on the drive."""

    model_config = ConfigDict(extra="ignore")

    run_id: str = Field(description="Run identifier")
    plan_id: str = Field(description="The plan it runs (content hash of mission and robot)")
    mission_name: str = Field(description="Name of the mission")
    state: Literal["queued", "running", "paused", "completed", "aborted", "faulted", "interrupted"]
    progress: float = Field(description="Fraction of the plan's samples done, 0..1")
    created_at: str | None = Field(None, description="ISO 8601 UTC")
    started_at: str | None = Field(None, description="ISO 8601 UTC")
    ended_at: str | None = Field(None, description="ISO 8601 UTC")
    reason: str | None = Field(None, description="Why it ended or changed state, in words")


class RunList(BaseModel):
    runs: list[RunOut] = Field(description="Newest first")
    limit: int
    offset: int
