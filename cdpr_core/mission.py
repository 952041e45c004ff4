"""The mission file: a versioned JSON document of waypoints and a speed profile.

Example (``missions/paper_example.json``)::

    {"schema_version": 1, "name": "paper_example",
     "waypoints": [{"x_mm": 200, "y_mm": 1300}, {"x_mm": 1800, "y_mm": 1250}, ...],
     "profile": {"kind": "equal_thirds", "v_max_mm_s": 200, "a_max_mm_s2": 200},
     "control_rate_hz": 1000}

Version 2 adds the plant's form of a waypoint: ``{"tube": 87, "elevation_mm": 32514}``
(optional ``wall``, default the station's, and ``across_mm``), instead of ``x_mm``/``y_mm``.
The model checks only the shape; ``cdpr_core.targets`` resolves a tube and an elevation
to frame x/y with the plant and the robot, once, when the mission is planned.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Literal, Self, get_args

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    SerializerFunctionWrapHandler,
    ValidationInfo,
    field_validator,
    model_serializer,
    model_validator,
)
from pydantic_core import PydanticCustomError

from cdpr_core._files import atomic_write_text, read_model
from cdpr_core._models import STRICT, printable_text
from cdpr_core.errors import InputError
from cdpr_core.robot import RobotConfig
from cdpr_core.text_rules import WORK_ORDER_MAX, WORK_ORDER_PATTERN, work_order_text

SCHEMA_VERSION = 2
# The first version with tube/elevation waypoints.
TUBE_FORM_VERSION = 2
MAX_WAYPOINTS = 10_000
# Ten times the largest frame a robot file allows: a point beyond is a typo, not a place
# (and its squared distances would overflow); a point inside it but off the frame is an
# infeasible mission, reported by the planner.
MAX_COORDINATE_MM = 1_000_000.0
ProfileKind = Literal["trapezoid", "equal_thirds", "s_curve", "time_optimal"]
PROFILE_KINDS: tuple[ProfileKind, ...] = get_args(ProfileKind)
# The limits each kind cannot do without; time_optimal takes its limits from the robot.
NEEDED_LIMITS: dict[ProfileKind, tuple[str, ...]] = {
    "trapezoid": ("v_max_mm_s", "a_max_mm_s2"),
    "equal_thirds": ("v_max_mm_s", "a_max_mm_s2"),
    "s_curve": ("v_max_mm_s", "a_max_mm_s2", "j_max_mm_s3"),
    "time_optimal": (),
}


# The paper's loop (Hong & Tan 2020, section 5), as the examples folder ships it: the one
# copy, also the example of the mission schema. It has no dwell, as the paper states none
# (the README's 38.658 s depends on that).
PAPER_EXAMPLE_PATH = Path(__file__).resolve().parents[1] / "missions" / "paper_example.json"
PAPER_EXAMPLE: dict[str, Any] = json.loads(PAPER_EXAMPLE_PATH.read_text())


_FORM_FIELDS = frozenset({"x_mm", "y_mm", "wall", "tube", "across_mm", "elevation_mm"})


def _absent_not_null_schema(schema: dict[str, Any]) -> None:
    """The JSON Schema of a waypoint: each form's fields may be left out, never null (as
    the model says: ``_absent_not_null``), so generated clients and fuzzers send no null."""
    schema["examples"] = [
        {"x_mm": 200, "y_mm": 700, "dwell_s": 2.0, "label": "tube 3"},
        {"tube": 87, "elevation_mm": 32514, "dwell_s": 2.0},
    ]
    for name in _FORM_FIELDS:
        field = schema["properties"][name]
        kinds = [k for k in field.pop("anyOf", []) if k.get("type") != "null"]
        if kinds:
            field.update(kinds[0])
        field.pop("default", None)


class Waypoint(BaseModel):
    """A defect to visit: where, and how long the camera holds still there.

    Where is either frame ``x_mm``/``y_mm`` or the plant's ``tube`` + ``elevation_mm``
    (with optional ``wall`` and ``across_mm``), never both.
    """

    model_config = ConfigDict(**STRICT, json_schema_extra=_absent_not_null_schema)

    x_mm: float | None = Field(
        None,
        ge=-MAX_COORDINATE_MM,
        le=MAX_COORDINATE_MM,
        description="x on the wall, mm from the left anchors (or give tube + elevation_mm)",
        examples=[200.0],
    )
    y_mm: float | None = Field(
        None,
        ge=-MAX_COORDINATE_MM,
        le=MAX_COORDINATE_MM,
        description="y on the wall, mm above the bottom anchors",
        examples=[1300.0],
    )
    wall: str | None = Field(
        None,
        min_length=1,
        max_length=50,
        description="Wall of the tube (absent: the wall the frame stands on); tube form only",
    )
    tube: int | None = Field(
        None,
        ge=0,
        le=1_000_000,
        description="Tube number, the plant's numbering (schema_version 2; or give x_mm/y_mm)",
        examples=[87],
    )
    across_mm: float | None = Field(
        None,
        ge=-MAX_COORDINATE_MM,
        le=MAX_COORDINATE_MM,
        description="Signed offset from the tube's axis, towards increasing u, mm (default 0)",
    )
    elevation_mm: float | None = Field(
        None,
        ge=-MAX_COORDINATE_MM,
        le=MAX_COORDINATE_MM,
        description="Elevation, plant datum, mm (with tube)",
        examples=[32514.0],
    )
    dwell_s: float = Field(
        0.0, ge=0, le=3600, description="Hold time for the camera at this point, s"
    )
    label: str | None = Field(None, max_length=100, description="Defect label, e.g. 'tube 14'")

    @field_validator("x_mm", "y_mm", "across_mm", "elevation_mm", "tube", "wall", mode="before")
    @classmethod
    def _absent_not_null(cls, value: Any, info: ValidationInfo) -> Any:
        # None means "not given" here; an explicit null is a wrong type, as it was before
        # these fields became optional (leave a field out rather than send null).
        if value is None:
            kind = {"tube": "integer", "wall": "string"}.get(str(info.field_name), "number")
            raise PydanticCustomError("null_refused", f"Input should be a valid {kind}")
        return value

    @field_validator("wall")
    @classmethod
    def _printable_wall(cls, value: str) -> str:
        return printable_text(value)

    @field_validator("tube", "elevation_mm")
    @classmethod
    def _one_form_only(cls, value: float, info: ValidationInfo) -> float:
        # Declared after x_mm/y_mm, so these name the field at fault; a default None is
        # never validated, so this runs only for a tube or elevation that was given.
        given = [name for name in ("x_mm", "y_mm") if info.data.get(name) is not None]
        if given:
            raise ValueError(
                f"this waypoint gives {' and '.join(given)} already: give either "
                "x_mm/y_mm or tube + elevation_mm, not both"
            )
        return value

    @model_validator(mode="after")
    def _one_whole_form(self) -> Self:
        frame = (self.x_mm is not None, self.y_mm is not None)
        tube = (self.tube is not None, self.elevation_mm is not None)
        if any(frame) and not all(frame):
            have, need = ("x_mm", "y_mm") if frame[0] else ("y_mm", "x_mm")
            raise ValueError(f"{need} is required with {have}")
        if any(tube) and not all(tube):
            have, need = ("tube", "elevation_mm") if tube[0] else ("elevation_mm", "tube")
            raise ValueError(f"{need} is required with {have}")
        if not any(frame) and not any(tube):
            raise ValueError("give where: x_mm and y_mm, or tube and elevation_mm")
        extras = [name for name in ("wall", "across_mm") if getattr(self, name) is not None]
        if extras and not any(tube):
            verb = "applies" if len(extras) == 1 else "apply"
            raise ValueError(
                f"{' and '.join(extras)} {verb} to a tube + elevation_mm waypoint only"
            )
        return self

    @model_serializer(mode="wrap")
    def _only_the_given_form(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        # A waypoint is written in the one form it was given: no nulls for the other.
        data: dict[str, Any] = handler(self)
        return {k: v for k, v in data.items() if v is not None or k not in _FORM_FIELDS}

    @property
    def in_tube_form(self) -> bool:
        """True when the waypoint gives a tube and an elevation rather than frame x/y."""
        return self.tube is not None

    @property
    def frame_mm(self) -> tuple[float, float]:
        """(x, y) in the frame, mm; a tube-form waypoint must be resolved first."""
        if self.x_mm is None or self.y_mm is None:
            raise InputError(
                "a tube + elevation_mm waypoint has no frame x/y until it is resolved with "
                "the plant (cdpr_core.targets.resolve_waypoints)",
                field="tube",
            )
        return self.x_mm, self.y_mm


class ProfileSpec(BaseModel):
    """Speed profile of every segment, with the platform's Cartesian limits.

    'trapezoid' and 'equal_thirds' need v_max and a_max, 's_curve' also j_max.
    'time_optimal' takes the winch, sensor and tension limits from the robot;
    v_max and a_max, when given, limit the platform as well.
    """

    model_config = ConfigDict(
        **STRICT,
        json_schema_extra={
            "examples": [
                {"kind": "equal_thirds", "v_max_mm_s": 200, "a_max_mm_s2": 200},
                {"kind": "time_optimal"},
                {"kind": "s_curve", "v_max_mm_s": 200, "a_max_mm_s2": 133.33, "j_max_mm_s3": 500},
                {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 200, "shaping": "zv"},
            ]
        },
    )

    kind: ProfileKind = Field(
        description="'trapezoid' (time-optimal for v_max, a_max), 'equal_thirds' (the paper's), "
        "'s_curve' (jerk-limited, time-optimal for v_max, a_max, j_max) or 'time_optimal' "
        "(fastest within the robot's cable and tension limits)"
    )
    v_max_mm_s: float | None = Field(
        None, gt=0, le=10_000, description="Platform speed limit, mm/s (optional for time_optimal)"
    )
    a_max_mm_s2: float | None = Field(
        None,
        gt=0,
        le=100_000,
        description="Platform acceleration limit, mm/s^2 (optional for time_optimal)",
    )
    j_max_mm_s3: float | None = Field(
        None, gt=0, le=10_000_000, description="Platform jerk limit, mm/s^3 (s_curve only)"
    )
    shaping: Literal["zv", "zvd"] | None = Field(
        None,
        description="Input shaping of every segment, tuned to the lowest sway mode at its stop: "
        "'zv' (half a sway period longer) or 'zvd' (a whole period, robust to a mistuned "
        "frequency); absent: none (cdpr_core.shaping)",
    )

    @model_validator(mode="after")
    def _limits_fit_the_kind(self) -> Self:
        missing = [name for name in NEEDED_LIMITS[self.kind] if getattr(self, name) is None]
        if missing:
            verb = "is" if len(missing) == 1 else "are"
            raise ValueError(f"{' and '.join(missing)} {verb} required for the {self.kind} profile")
        if self.j_max_mm_s3 is not None and self.kind != "s_curve":
            raise ValueError(f"j_max_mm_s3 applies to the s_curve profile only, not {self.kind}")
        return self


class Mission(BaseModel):
    """A saved inspection mission. ``schema_version`` absent means the current one."""

    model_config = ConfigDict(**STRICT, json_schema_extra={"examples": [PAPER_EXAMPLE]})

    schema_version: int = Field(
        SCHEMA_VERSION, description=f"File format version; this console reads {SCHEMA_VERSION}"
    )
    name: str = Field(min_length=1, max_length=100, description="Mission name")
    waypoints: list[Waypoint] = Field(
        min_length=1,
        max_length=MAX_WAYPOINTS,
        description=f"Defects in visiting order, at most {MAX_WAYPOINTS}",
    )
    profile: ProfileSpec = Field(description="Speed profile and limits of every segment")
    control_rate_hz: float = Field(
        1000.0, ge=10, le=10_000, description="Drive control rate: setpoints per second, Hz"
    )
    robot: RobotConfig | None = Field(
        None, description="The robot this mission was planned for (absent: the installation's)"
    )
    work_order: str | None = Field(
        None,
        max_length=WORK_ORDER_MAX,
        json_schema_extra={"pattern": WORK_ORDER_PATTERN},  # checked, with words, below
        description="The maintenance system's order number (SAP PM, Maximo), quoted by the "
        "runs, findings and reports of this mission",
    )

    @field_validator("schema_version")
    @classmethod
    def _known_version(cls, value: int) -> int:
        if value > SCHEMA_VERSION:
            raise ValueError(
                f"version {value} is newer than this console understands ({SCHEMA_VERSION}); "
                "update the console to open it"
            )
        if value < 1:
            raise ValueError(f"version {value} is not a known mission format")
        return value

    @field_validator("waypoints")
    @classmethod
    def _forms_of_this_version(
        cls, waypoints: list[Waypoint], info: ValidationInfo
    ) -> list[Waypoint]:
        version = info.data.get("schema_version")
        if version is not None and version < TUBE_FORM_VERSION:
            tubes = [i for i, w in enumerate(waypoints) if w.in_tube_form]
            if tubes:
                raise ValueError(
                    f"waypoint {tubes[0]} gives a tube and an elevation, which schema_version "
                    f"{version} does not know: set schema_version {TUBE_FORM_VERSION}"
                )
        return waypoints

    @field_validator("name")
    @classmethod
    def _printable_name(cls, value: str) -> str:
        return printable_text(value)

    @field_validator("work_order")
    @classmethod
    def _work_order_rule(cls, value: str | None) -> str | None:
        return None if value is None else work_order_text(value)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Mission:
        """Read a mission file; a bad one raises MissionFileError naming the field."""
        return read_model(cls, path)

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write atomically: a crash mid-write leaves the old file or the new one."""
        atomic_write_text(path, self.to_json() + "\n")

    def to_json(self) -> str:
        return self.model_dump_json(indent=2, exclude_none=True)


def field_bounds(model: type[BaseModel], name: str) -> tuple[float | None, float | None]:
    """(lowest, highest) a field of ``model`` admits, read from its ``Field(ge/gt, le/lt)``,
    so that an editor's ranges are the model's and never a copy (None: unbounded). A
    strict bound (gt, lt) is reported as the value itself: the caller says "above"."""
    low: float | None = None
    high: float | None = None
    for rule in model.model_fields[name].metadata:
        for attr in ("ge", "gt"):
            if getattr(rule, attr, None) is not None:
                low = float(getattr(rule, attr))
        for attr in ("le", "lt"):
            if getattr(rule, attr, None) is not None:
                high = float(getattr(rule, attr))
    return low, high


def max_length_of(model: type[BaseModel], name: str) -> int:
    """The ``max_length`` of a text or list field of ``model``."""
    for rule in model.model_fields[name].metadata:
        length = getattr(rule, "max_length", None)
        if length is not None:
            return int(length)
    raise ValueError(f"{model.__name__}.{name} has no max_length")
