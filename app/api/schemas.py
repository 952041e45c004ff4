"""Wire models of the REST API: one per use, with units in names and examples."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictBool, field_validator, model_validator

from app.api.wire.plans import PlanRoute, PlanSummary
from app.drive import FaultKind
from app.findings.vocabulary import WORK_ORDER_MAX, WORK_ORDER_PATTERN, work_order_text
from app.missions.store import MISSION_NAME_MAX as MISSION_NAME_MAX
from app.missions.store import MISSION_NAME_PATTERN as MISSION_NAME_PATTERN
from app.missions.store import MISSION_NAME_RULE as MISSION_NAME_RULE
from cdpr_core import Mission
from cdpr_core.mission import PAPER_EXAMPLE

# What the idempotency store accepts (printable, 1 to 200), as the schema can say it:
# visible ASCII with no space at either end (HTTP strips those, leaving another key).
IDEMPOTENCY_KEY_PATTERN = r"^[!-~]([ -~]*[!-~])?$"
IDEMPOTENCY_KEY_RULE = "an Idempotency-Key is 1 to 200 characters of visible ASCII and spaces"


class Problem(BaseModel):
    """An error, as application/problem+json (RFC 9457)."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "type": "about:blank",
                    "title": "Invalid request",
                    "status": 422,
                    "detail": "waypoints.0.x_mm: Input should be a valid number",
                    "errors": [
                        {"field": "waypoints.0.x_mm", "reason": "Input should be a valid number"}
                    ],
                }
            ]
        }
    )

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
    warnings: list[str] | None = Field(
        None, description="For an infeasible mission: what looked wrong besides the limits"
    )


class MissionIn(Mission):
    """A mission to store: its name is also its file name, so it is stricter than a file's."""

    name: str = Field(
        min_length=1,
        max_length=MISSION_NAME_MAX,
        pattern=MISSION_NAME_PATTERN,
        description="Mission name and file name (without .json)",
    )


class MissionOut(BaseModel):
    """A stored mission with its version (also sent as the ETag header)."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "name": "paper_example",
                    "version": "a72e28030d55654d",
                    "modified_at": "2026-12-14T18:11:41+00:00",
                    "mission": PAPER_EXAMPLE,
                    "error": None,
                }
            ]
        }
    )

    name: str = Field(description="Mission name, also its file name without .json")
    version: str = Field(description="Content hash of the file; send it in If-Match to change it")
    modified_at: str = Field(description="Last write, ISO 8601 UTC")
    mission: Mission | None = Field(description="The mission, or null when the file is invalid")
    error: str | None = Field(None, description="Why the file is not a valid mission, if it is not")
    read_only: bool = Field(
        False,
        description="An example shipped with the console: it cannot be replaced or deleted; "
        "save a copy under another name",
    )


class MissionList(BaseModel):
    """Every mission file in the missions folder."""

    model_config = ConfigDict(json_schema_extra={"examples": [{"missions": []}]})

    missions: list[MissionOut] = Field(description="Every mission file, sorted by name")


class PlanRequest(BaseModel):
    """Plan an inline mission, or a stored one by name: exactly one of the two."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [{"mission": PAPER_EXAMPLE}],
            # No JSON Schema "oneOf" for the rule: bare "required" branches made generated
            # clients type the whole body as Any. The validator below keeps the rule (422).
        },
    )

    mission: Mission | None = Field(None, description="An inline mission document")
    mission_name: str | None = Field(
        None,
        description="The name of a stored mission",
        max_length=MISSION_NAME_MAX,
        pattern=MISSION_NAME_PATTERN,
    )
    order: Literal["as_given", "fastest"] = Field(
        "as_given",
        description="'fastest' reorders the defects after the first waypoint (the start) to "
        "the order the planner times fastest, each keeping its label and dwell; at most "
        "200 defects",
    )
    closed: StrictBool = Field(
        False, description="With order 'fastest': a route that returns to the start"
    )

    @model_validator(mode="after")
    def _exactly_one(self) -> PlanRequest:
        if (self.mission is None) == (self.mission_name is None):
            raise ValueError("give exactly one of 'mission' and 'mission_name'")
        return self


class SegmentOut(BaseModel):
    """One straight segment of a plan."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "index": 0,
                    "start_mm": [200.0, 1300.0],
                    "end_mm": [1800.0, 1250.0],
                    "length_mm": 1600.78,
                    "start_time_s": 0.0,
                    "duration_s": 12.006,
                    "peak_speed_mm_s": 200.0,
                    "accel_mm_s2": 49.98,
                    "limited_by": [],
                }
            ]
        }
    )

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

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "plan_id": "e8230b9ce125e4c4f67e643e22fc021c",
                    "mission_name": "paper_example",
                    "duration_s": 38.658,
                    "n_samples": 38659,
                    "control_rate_hz": 1000.0,
                    "summary": {"lowest_tension_margin_n": 3.19, "path_length_mm": 5154.35},
                    "segments": [],
                    "warnings": [],
                }
            ]
        }
    )

    plan_id: str = Field(description="Content hash of mission and robot: same inputs, same id")
    mission_name: str = Field(description="Name of the planned mission")
    duration_s: float = Field(description="Total time including dwell, s")
    n_samples: int = Field(description="Samples, one per control cycle")
    control_rate_hz: float = Field(description="Drive control rate, Hz")
    summary: PlanSummary = Field(
        description="Peaks and margins: peak_cable_speed_mm_s, peak_cable_accel_mm_s2, "
        "tension_min_n, tension_max_n, lowest_tension_margin_n, path_length_mm, ..."
    )
    segments: list[SegmentOut] = Field(description="Per-segment data")
    warnings: list[str] = Field(description="Things the planner changed or noticed, in words")
    order: list[int] | None = Field(
        None,
        description="From POST: the visiting order planned, as indices into the waypoints "
        "given (0 first; a closed route ends with 0 again)",
    )
    time_saved_s: float | None = Field(
        None, description="From POST: the given order's time less this plan's, s"
    )
    route: PlanRoute | None = Field(
        None,
        description="From POST: how the order was found: method ('as_given', 'exact', "
        "'local search'), given_time_s, time_s, lower_bound_s, gap_fraction, ...",
    )


class SamplesOut(BaseModel):
    """Decimated plan samples as columns."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "plan_id": "e8230b9ce125e4c4f67e643e22fc021c",
                    "rate_hz": 10.0,
                    "n_samples": 2,
                    "columns": ["t_s", "x_mm"],
                    "data": {"t_s": [0.0, 0.1], "x_mm": [200.0, 200.08]},
                }
            ]
        }
    )

    plan_id: str = Field(description="The plan the samples belong to")
    rate_hz: float = Field(description="Effective sample rate after decimation, Hz")
    n_samples: int = Field(description="Rows in each column")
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
    work_order: str | None = Field(
        None,
        max_length=WORK_ORDER_MAX,
        description="The CMMS or MES order number (at most 64 printable characters); "
        "absent: the mission's own work_order, if it has one",
        json_schema_extra={"pattern": WORK_ORDER_PATTERN},  # checked by the validator below
    )

    @field_validator("work_order")
    @classmethod
    def _printable_work_order(cls, value: str | None) -> str | None:
        return None if value is None else work_order_text(value)


class RunContinue(BaseModel):
    """Continue a faulted, aborted or interrupted run over the defects it did not capture."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [{}]})

    use_run_copy: StrictBool = Field(
        False,
        description="Continue with the run's own copy of the mission even though the "
        "mission file changed since (without it that is refused, naming the version)",
    )


class FaultIn(BaseModel):
    """A fault to inject into the simulated drive."""

    model_config = ConfigDict(
        extra="forbid", json_schema_extra={"examples": [{"kind": "slack_cable"}]}
    )

    kind: FaultKind = Field(description="Which fault the simulator should produce")


class Health(BaseModel):
    """Liveness of the console."""

    model_config = ConfigDict(
        json_schema_extra={"examples": [{"status": "ok", "version": "0.1.0"}]}
    )

    status: Literal["ok"] = Field("ok", description="'ok' while the service answers")
    version: str = Field(description="Console version")


class RunOut(BaseModel):
    """A run of a plan on the drive."""

    model_config = ConfigDict(
        extra="ignore",
        json_schema_extra={
            "examples": [
                {
                    "run_id": "3dca2d29874a49ac88794a5b1e467427",
                    "plan_id": "6b9cec81e8336b918e319b14137288dc",
                    "mission_name": "wall_b_row_3",
                    "state": "completed",
                    "progress": 1.0,
                    "created_at": "2026-12-14T18:11:45.024+00:00",
                    "started_at": "2026-12-14T18:11:45.032+00:00",
                    "ended_at": "2026-12-14T18:11:57.634+00:00",
                    "reason": "completed: final position error 0.00 mm",
                }
            ]
        },
    )

    run_id: str = Field(description="Run identifier")
    plan_id: str = Field(description="The plan it runs (content hash of mission and robot)")
    mission_name: str = Field(description="Name of the mission")
    state: Literal[
        "queued", "running", "paused", "completed", "aborted", "faulted", "interrupted"
    ] = Field(description="Where the run is in its life")
    progress: float = Field(description="Fraction of the plan's samples done, 0..1")
    created_at: str | None = Field(None, description="ISO 8601 UTC")
    started_at: str | None = Field(None, description="ISO 8601 UTC")
    ended_at: str | None = Field(None, description="ISO 8601 UTC")
    reason: str | None = Field(None, description="Why it ended or changed state, in words")
    stopping: bool = Field(
        False,
        description="The run has ended but the platform is still coming to rest: a new "
        "dispatch (409) and a fault reset wait until this is false; the run's events then "
        "say 'at rest: the drive is free for the next run'",
    )
    continues: str | None = Field(
        None, description="The run this one continues (POST /runs/{id}/continue), if any"
    )
    continued_by: str | None = Field(None, description="The run that continues this one, if any")


class RunList(BaseModel):
    """A page of runs."""

    model_config = ConfigDict(
        json_schema_extra={"examples": [{"runs": [], "limit": 20, "offset": 0}]}
    )

    runs: list[RunOut] = Field(description="Newest first")
    limit: int = Field(description="Page size asked for")
    offset: int = Field(description="Runs skipped, newest first")
