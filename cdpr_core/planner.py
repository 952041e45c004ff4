"""Plan a mission: straight segments, speed profiles, every sample checked.

``plan_mission`` samples each segment on the drive's control grid (period
Ts = 1 / control_rate_hz), stretching a segment whose duration is not a whole
number of cycles to the next whole number (its speed and acceleration only go
down), so the last sample of every segment is its end waypoint exactly. It
evaluates inverse kinematics and the driven tensions at every sample and
checks every limit there, all vectorized over samples.

Sample layout: sample 0 at rest on waypoint 0, then for each waypoint j its
dwell (held samples), then the motion of segment j (its last sample on
waypoint j + 1), and so on. ``t_s = arange(N) * Ts``.

The stages, each vectorized over samples: timing, sample layout and motion
(``cdpr_core.sampling``), then the cables and tensions, the segments
(``plan_segments``) and the checks (``cdpr_core.checks``). ``Plan.at_time(t_s)``
reads the plan between its samples, as ruckig's trajectory does.
"""

from __future__ import annotations

import copy
import hashlib
import json
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_core.camera import exposure_problems
from cdpr_core.checks import check_plan
from cdpr_core.errors import InputError, PlanningError, Violation
from cdpr_core.kinematics import cable_state
from cdpr_core.mission import Mission, Waypoint
from cdpr_core.plant import Plant, Station
from cdpr_core.profiles import Profile
from cdpr_core.robot import RobotConfig
from cdpr_core.sampling import GENERIC_PROFILES as GENERIC_PROFILES
from cdpr_core.sampling import MAX_PLAN_SAMPLES as MAX_PLAN_SAMPLES
from cdpr_core.sampling import PLAN_BYTES_PER_SAMPLE as PLAN_BYTES_PER_SAMPLE
from cdpr_core.sampling import (
    SampleLayout,
    SampleMotion,
    SegmentTiming,
    sample_layout,
    sample_motion,
    segment_timing,
)
from cdpr_core.settle import SettlePrediction, predict_settle
from cdpr_core.statics import tension_margin_n, tensions_from_geometry
from cdpr_core.targets import Target, resolve_waypoints, targets_of

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

# Part of every plan_id: a planner that samples differently makes different ids.
PLANNER_VERSION = "1"


@dataclass(frozen=True)
class Segment:
    """One straight move between consecutive waypoints (after merging duplicates)."""

    index: int
    start_mm: tuple[float, float]
    end_mm: tuple[float, float]
    length_mm: float
    start_time_s: float
    duration_s: float
    peak_speed_mm_s: float
    accel_mm_s2: float
    first_sample: int
    last_sample: int
    limited_by: tuple[str, ...] = ()  # which limit binds when, if the profile says

    def to_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "start_mm": list(self.start_mm),
            "end_mm": list(self.end_mm),
            "length_mm": self.length_mm,
            "start_time_s": self.start_time_s,
            "duration_s": self.duration_s,
            "peak_speed_mm_s": self.peak_speed_mm_s,
            "accel_mm_s2": self.accel_mm_s2,
            "limited_by": list(self.limited_by),
        }


@dataclass(frozen=True)
class PlanState:
    """The plan at given times (``Plan.at_time``), like ruckig's ``at_time``: shapes are
    those of ``t_s`` followed by the column's, e.g. position_mm (..., 2) for t_s (...).

    t_s the times asked, clamped to [0, duration_s]; position_mm, velocity_mm_s,
    accel_mm_s2 (..., 2); cable_length_mm (..., 4) L1..L4; tension_n (..., 2) T2, T3;
    segment_index (...) the segment moving at that time (the next sample's), -1 without
    one.
    """

    t_s: Array
    position_mm: Array
    velocity_mm_s: Array
    accel_mm_s2: Array
    cable_length_mm: Array
    tension_n: Array
    segment_index: IntArray


@dataclass(frozen=True)
class Plan:
    """A sampled, checked mission. Arrays have one row per control cycle.

    t_s (N,); position_mm, velocity_mm_s, accel_mm_s2 (N, 2); cable_length_mm,
    cable_speed_mm_s, cable_accel_mm_s2 (N, 4) ordered L1..L4; tension_n (N, 2)
    for T2, T3; segment_index (N,); waypoint_index (N,): the waypoint the
    platform rests on at that sample, else -1. ``waypoints`` are in frame form (a tube
    and an elevation resolved); ``targets`` gives each of them in both forms, and
    ``station`` is where the frame stood when it was planned (None: planned without
    the plant); ``plan_id`` covers it, so a plan is never run after the frame moved.
    """

    mission: Mission
    robot: RobotConfig
    plan_id: str
    waypoints: list[Waypoint]
    t_s: Array
    position_mm: Array
    velocity_mm_s: Array
    accel_mm_s2: Array
    cable_length_mm: Array
    cable_speed_mm_s: Array
    cable_accel_mm_s2: Array
    tension_n: Array
    segment_index: IntArray
    waypoint_index: IntArray
    arrival_sample: IntArray
    departure_sample: IntArray
    segments: list[Segment]
    warnings: list[str] = field(default_factory=list)
    violations: list[Violation] = field(default_factory=list)
    station: Station | None = None
    targets: tuple[Target, ...] = ()

    @property
    def control_rate_hz(self) -> float:
        return self.mission.control_rate_hz

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    @property
    def feasible(self) -> bool:
        return not self.violations

    def at_time(self, t_s: ArrayLike) -> PlanState:
        """The plan at times ``t_s`` (s, any shape), vectorized: exactly the samples at the
        sample times, linear between neighbouring samples, clamped to [0, duration_s]
        (a NaN time reads as 0). Quantities between samples are interpolated, not
        re-evaluated: within one control cycle the profile is that close to a line."""
        asked = np.asarray(t_s, dtype=np.float64)
        t = np.clip(np.where(np.isnan(asked), 0.0, asked), 0.0, self.duration_s)
        last = self.t_s.size - 1
        # The sample at or before t, and the weight of the one after it: at a sample's own
        # time the weight is exactly 0 (or 1 at the last), so the sample comes back exactly.
        i = np.clip(np.searchsorted(self.t_s, t, side="right") - 1, 0, max(last - 1, 0))
        j = np.minimum(i + 1, last)
        span = self.t_s[j] - self.t_s[i]
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.where(span > 0, (t - self.t_s[i]) / span, 0.0)

        def between(column: Array) -> Array:
            weight = w.reshape(w.shape + (1,) * (column.ndim - 1))
            return np.asarray(column[i] * (1.0 - weight) + column[j] * weight, dtype=np.float64)

        return PlanState(
            t_s=t,
            position_mm=between(self.position_mm),
            velocity_mm_s=between(self.velocity_mm_s),
            accel_mm_s2=between(self.accel_mm_s2),
            cable_length_mm=between(self.cable_length_mm),
            tension_n=between(self.tension_n),
            segment_index=np.where(w > 0, self.segment_index[j], self.segment_index[i]),
        )

    @property
    def setpoints_mm(self) -> Array:
        """The drive's buffer: one (L2, L3) length setpoint per control cycle, (N, 2) mm."""
        return self.cable_length_mm[:, 1:3]

    @property
    def setpoint_increments_mm(self) -> Array:
        """Per-cycle increments dL of L2, L3 ("position discrete differentiation"), (N-1, 2)."""
        return np.diff(self.setpoints_mm, axis=0)

    @cached_property
    def settle(self) -> SettlePrediction:
        """The settle prediction at each stop (cdpr_core/settle.py), computed once a plan:
        it costs about 14 ms, and the summary, the dispatcher and the scene all ask."""
        return predict_settle(self)

    def summary(self) -> dict[str, Any]:
        """A JSON-friendly overview: duration, peaks, margins, segments, warnings, violations.

        Computed once a plan (2.5 ms of reductions over the paper's 38,659 samples, asked
        for by every GET of the plan); each call gets a copy of its own to change."""
        return copy.deepcopy(self._summary)

    @cached_property
    def _summary(self) -> dict[str, Any]:
        speed, accel = np.abs(self.cable_speed_mm_s), np.abs(self.cable_accel_mm_s2)
        margin = tension_margin_n(self.robot, self.tension_n)
        profile = self.mission.profile
        return {
            "plan_id": self.plan_id,
            "mission_name": self.mission.name,
            "profile": profile.model_dump(),
            "control_rate_hz": self.control_rate_hz,
            "duration_s": self.duration_s,
            "n_samples": int(self.t_s.size),
            "n_waypoints": len(self.waypoints),
            "n_segments": len(self.segments),
            "path_length_mm": float(sum(s.length_mm for s in self.segments)),
            "peak_cable_speed_mm_s": {
                "L2": float(speed[:, 1].max()),
                "L3": float(speed[:, 2].max()),
            },
            "peak_cable_accel_mm_s2": {
                "L2": float(accel[:, 1].max()),
                "L3": float(accel[:, 2].max()),
            },
            "peak_sensor_speed_mm_s": {
                "L1": float(speed[:, 0].max()),
                "L4": float(speed[:, 3].max()),
            },
            "tension_min_n": {
                "T2": float(self.tension_n[:, 0].min()),
                "T3": float(self.tension_n[:, 1].min()),
            },
            "tension_max_n": {
                "T2": float(self.tension_n[:, 0].max()),
                "T3": float(self.tension_n[:, 1].max()),
            },
            "lowest_tension_margin_n": float(margin.min()),
            "feasible": self.feasible,
            "segments": [s.to_dict() for s in self.segments],
            "warnings": list(self.warnings),
            "violations": [v.to_dict() for v in self.violations],
            "station": None if self.station is None else self.station.model_dump(),
            "targets": [t.to_dict() for t in self.targets],
            "settle": self.settle.to_dict([w.label for w in self.waypoints[1:]]),
        }


def plan_id_for(mission: Mission, robot: RobotConfig, station: Station | None = None) -> str:
    """Content hash of mission, robot and station: the same ones always give the same id,
    and a plan made before the frame moved has another id than one made after."""
    content: dict[str, Any] = {
        "planner": PLANNER_VERSION,
        # The file's version moves nothing: a version 1 file and the same mission saved as
        # version 2 are the same plan (the scene's draft saves version 2).
        "mission": mission.model_dump(
            mode="json", exclude={"robot", "schema_version"}, exclude_none=True
        ),
        "robot": robot.model_dump(mode="json", exclude={"notes"}),  # notes move nothing
    }
    if station is not None:
        content["station"] = station.model_dump(mode="json")
    blob = json.dumps(content, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:32]


SMALL_COORDINATE_MM = 10.0  # no frame is 10 mm across: smaller everywhere reads as metres


def _unit_warnings(waypoints: list[Waypoint]) -> list[str]:
    """A mission in metres sent as millimetres (x 0.4, y 0.9) plans, and fails on tensions."""
    if all(max(abs(x), abs(y)) < SMALL_COORDINATE_MM for x, y in (w.frame_mm for w in waypoints)):
        return [
            f"every coordinate is under {SMALL_COORDINATE_MM:g} mm: did you mean millimetres? "
            "(x_mm and y_mm are millimetres: 0.4 m is 400)"
        ]
    return []


def _merge_duplicates(waypoints: list[Waypoint]) -> tuple[list[Waypoint], list[str]]:
    """Merge consecutive identical waypoints (a double click), keeping the longer dwell."""
    merged: list[Waypoint] = [waypoints[0]]
    warnings: list[str] = []
    for index, wp in enumerate(waypoints[1:], start=1):
        last = merged[-1]
        if wp.frame_mm == last.frame_mm:
            merged[-1] = last.model_copy(
                update={"dwell_s": max(last.dwell_s, wp.dwell_s), "label": last.label or wp.label}
            )
            warnings.append(
                f"waypoint {index + 1} repeats waypoint {index} at ({wp.x_mm:g}, {wp.y_mm:g}) mm: "
                "merged into one, keeping the longer dwell"
            )
        else:
            merged.append(wp)
    return merged, warnings


def _choose_robot(mission: Mission, robot: RobotConfig | None) -> tuple[RobotConfig, list[str]]:
    if robot is None:
        return mission.robot or RobotConfig(), []
    if mission.robot is not None and mission.robot != robot:
        return robot, [
            "the mission was saved for a different robot; it was planned for the robot in use"
        ]
    return robot, []


def _limited_by(shape: Profile, duration_s: float) -> tuple[str, ...]:
    """Which limit binds when, from a profile that can say (``limited_by_for``), at its
    stretched duration; empty for profiles that cannot."""
    describe = getattr(shape, "limited_by_for", None)
    return tuple(describe(duration_s)) if callable(describe) else ()


def plan_mission(
    mission: Mission,
    robot: RobotConfig | None = None,
    *,
    raise_on_violation: bool = True,
    max_samples: int | None = None,
    plant: Plant | None = None,
) -> Plan:
    """Sample and check ``mission`` on ``robot`` (default: the mission's, else the default).

    With ``plant``, tube + elevation waypoints are resolved at its station (InputError in
    words when a target is off the wall or out of this station's reach), the plan
    carries the station and every target's plant address, and its id covers the station.

    ``max_samples`` lowers MAX_PLAN_SAMPLES: a longer plan is refused (PlanTooLargeError)
    before its arrays are allocated.

    Raises PlanningError with every violation when the mission is infeasible
    (the error carries the plan); with ``raise_on_violation=False`` the plan
    is returned with its ``violations`` instead.
    """
    robot, warnings = _choose_robot(mission, robot)
    # A dwell is a stop for a picture: one shorter than the exposure would take it moving.
    # Checked on the mission's own waypoints, so the field names the user's index.
    too_short = exposure_problems(mission, robot)
    if too_short:
        raise InputError(too_short)
    waypoints, merge_warnings = _merge_duplicates(resolve_waypoints(mission, robot, plant))
    warnings += merge_warnings + _unit_warnings(waypoints)
    rate = mission.control_rate_hz
    points = np.array([w.frame_mm for w in waypoints], dtype=np.float64)
    dwell = np.array([w.dwell_s for w in waypoints], dtype=np.float64)

    timing = segment_timing(mission.profile, robot, points, dwell, rate, max_samples)
    layout = sample_layout(timing, rate)
    motion = sample_motion(points, timing, layout)
    pos, vel, acc = motion.position_mm, motion.velocity_mm_s, motion.accel_mm_s2
    with np.errstate(divide="ignore", invalid="ignore"):
        lengths, speeds, accels, ux, uy = cable_state(robot, pos[0], pos[1], vel, acc)
        tension = tensions_from_geometry(robot, ux, uy, acc)
    t_s = np.arange(layout.n) / rate
    plan = Plan(
        mission=mission,
        robot=robot,
        plan_id=plan_id_for(mission, robot, None if plant is None else plant.station),
        waypoints=waypoints,
        t_s=t_s,
        position_mm=pos.T,
        velocity_mm_s=vel.T,
        accel_mm_s2=acc.T,
        cable_length_mm=lengths.T,
        cable_speed_mm_s=speeds.T,
        cable_accel_mm_s2=accels.T,
        tension_n=tension.T,
        segment_index=layout.segment_index,
        waypoint_index=layout.waypoint_index,
        arrival_sample=layout.arrival_sample,
        departure_sample=layout.departure_sample,
        segments=plan_segments(points, t_s, timing, layout, motion),
        warnings=warnings,
        station=None if plant is None else plant.station,
        targets=targets_of(points, plant),
    )
    violations = check_plan(plan, segment_accel_mm_s2=timing.accel_mm_s2)
    plan.violations.extend(violations)
    if violations and raise_on_violation:
        raise PlanningError(violations, plan)
    return plan


def plan_segments(
    points_mm: Array,
    t_s: Array,
    timing: SegmentTiming,
    layout: SampleLayout,
    motion: SampleMotion,
) -> list[Segment]:
    """The last stage: each segment named, with its times, samples and peaks taken from the
    samples themselves, whatever the profile kind. points_mm (K + 1, 2); t_s (n,)."""
    n_seg = points_mm.shape[0] - 1
    if n_seg == 0:
        return []
    first = layout.segment_first
    peak_speed = np.maximum.reduceat(np.abs(motion.sd_mm_s), first)
    peak_accel = np.maximum.reduceat(np.abs(motion.sdd_mm_s2), first)
    start_time = t_s[first]
    shapes, duration = timing.shapes, timing.duration_s
    return [
        Segment(
            index=i,
            start_mm=(float(points_mm[i, 0]), float(points_mm[i, 1])),
            end_mm=(float(points_mm[i + 1, 0]), float(points_mm[i + 1, 1])),
            length_mm=float(timing.length_mm[i]),
            start_time_s=float(start_time[i]),
            duration_s=float(duration[i]),
            peak_speed_mm_s=float(peak_speed[i]),
            accel_mm_s2=float(peak_accel[i]),
            first_sample=int(first[i]),
            last_sample=int(layout.segment_last[i]),
            limited_by=_limited_by(shapes[i], float(duration[i])) if shapes else (),
        )
        for i in range(n_seg)
    ]
