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
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cdpr_core.camera import exposure_problems
from cdpr_core.checks import check_plan
from cdpr_core.errors import InputError, PlanningError, PlanTooLargeError, Violation
from cdpr_core.jerk_limited import build_s_curve
from cdpr_core.kinematics import cable_state
from cdpr_core.mission import Mission, ProfileSpec, Waypoint
from cdpr_core.plant import Plant, Station
from cdpr_core.profiles import (
    Profile,
    TimeScaled,
    Trapezoid,
    equal_thirds_params,
    trapezoid_params,
    trapezoid_phase_samples,
)
from cdpr_core.robot import RobotConfig
from cdpr_core.settle import SettlePrediction, predict_settle
from cdpr_core.shaping import shape_segments
from cdpr_core.statics import tension_margin_n, tensions_from_geometry
from cdpr_core.targets import Target, resolve_waypoints, targets_of
from cdpr_core.topp import build_time_optimal

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

# Profile kinds without a closed-form trapezoid: each builds one Profile per segment
# from the spec, the robot and the segments' start and end points, shapes (K, 2).
ProfileBuilder = Callable[[ProfileSpec, RobotConfig, Array, Array], list[Profile]]
GENERIC_PROFILES: dict[str, ProfileBuilder] = {
    "s_curve": build_s_curve,
    "time_optimal": build_time_optimal,
}

# A plan keeps every sample in memory (about 180 bytes each, several times that while it
# is planned: 2 M samples peak near 1 GB): about 33 minutes at 1 kHz. Longer is refused.
MAX_PLAN_SAMPLES = 2_000_000

# Bytes a plan holds per sample: 21 float64 columns (t_s; x, y position, velocity and
# acceleration; four cable lengths, speeds and accelerations; two tensions) and two int64
# (segment and waypoint index). A caller that holds plans in memory bounds them with it.
PLAN_BYTES_PER_SAMPLE = (1 + 3 * 2 + 3 * 4 + 2) * 8 + 2 * 8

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
        """A JSON-friendly overview: duration, peaks, margins, segments, warnings, violations."""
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


def _cycles_within_budget(
    move_s: Array, dwell_s: Array, rate_hz: float, max_samples: int | None = None
) -> tuple[Array, Array]:
    """Control cycles of each move (at least one) and each dwell, as whole-number floats.

    Refuses, before anything large is allocated, a plan whose samples cannot be held: a move
    that never ends (limits so small its duration overflows) or a mission over
    MAX_PLAN_SAMPLES (or the caller's lower ``max_samples``). move_s (K,) nominal segment
    durations, s; dwell_s (K + 1,) dwells, s.
    """
    never = np.flatnonzero(~np.isfinite(move_s) | (move_s < 0))
    if never.size:
        raise InputError(
            f"segment {int(never[0])} would never end: the profile's limits are too small",
            "profile",
        )
    with np.errstate(over="ignore"):  # an overflow is an infinite count: refused below
        move_cycles = np.maximum(np.ceil(move_s * rate_hz - 1e-9), 1)
        dwell_cycles = np.ceil(dwell_s * rate_hz - 1e-9)
        move_samples, dwell_samples = float(move_cycles.sum()), float(dwell_cycles.sum())
    n = 1.0 + move_samples + dwell_samples
    limit = MAX_PLAN_SAMPLES if max_samples is None else min(MAX_PLAN_SAMPLES, max_samples)
    if n > limit:
        field, cause = (
            ("profile", "raise the profile's limits")
            if move_samples >= dwell_samples
            else ("waypoints", "shorten the dwells")
        )
        raise PlanTooLargeError(
            f"the mission would need {n:,.0f} samples (about {_megabytes(n)}, "
            f"{n / rate_hz:,.0f} s at {rate_hz:g} Hz); a plan holds at most {limit:,} samples "
            f"here (about {_megabytes(limit)}, {limit / rate_hz:,.0f} s at this rate): {cause}, "
            "lower control_rate_hz or split the mission",
            field,
            n_samples=n,
            max_samples=limit,
        )
    return move_cycles, dwell_cycles


def _megabytes(n_samples: float) -> str:
    if not np.isfinite(n_samples):
        return "unbounded memory"
    megabytes = n_samples * PLAN_BYTES_PER_SAMPLE / 1e6
    return f"{megabytes:,.0f} MB" if megabytes >= 9.95 else f"{megabytes:.1f} MB"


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
    n_wp = len(waypoints)

    # Per segment: length, direction, profile, stretched to whole cycles.
    delta = np.diff(points, axis=0)
    length = np.hypot(delta[:, 0], delta[:, 1])
    direction = delta / length[:, None] if length.size else delta
    profile = mission.profile
    generic = GENERIC_PROFILES.get(profile.kind)
    if generic is None:  # the trapezoid kinds: closed form, evaluated for all segments at once
        v_max, a_max = profile.v_max_mm_s, profile.a_max_mm_s2
        if v_max is None or a_max is None:  # ProfileSpec refuses this already
            raise InputError(f"v_max_mm_s and a_max_mm_s2 are needed for {profile.kind}", "profile")
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):  # checked below
            if profile.kind == "equal_thirds":
                cruise, accel = equal_thirds_params(length, v_max)
            else:
                cruise, accel = trapezoid_params(length, v_max, a_max)
            nominal_s = length / cruise + cruise / accel
        shapes: list[Profile] = []
    else:
        shapes = generic(profile, robot, points[:-1], points[1:])
        nominal_s = np.array([shape.duration_s for shape in shapes], dtype=np.float64)
        cruise = accel = np.ones_like(length)
    if profile.shaping is not None:  # any kind: its segments convolved with the shaper
        if not shapes:  # trapezoid kinds; cruise and accel stay the base's for the checks
            shapes = [Trapezoid(*row) for row in zip(length.tolist(), cruise, accel, strict=True)]
        shapes = shape_segments(shapes, robot, points[1:], profile.shaping)
        nominal_s = np.array([shape.duration_s for shape in shapes], dtype=np.float64)
    move_cycles, dwell_cycles_f = _cycles_within_budget(nominal_s, dwell, rate, max_samples)
    cycles = move_cycles.astype(np.int64)
    stretch = nominal_s / (cycles / rate)
    cruise, accel, duration = cruise * stretch, accel * stretch**2, cycles / rate
    dwell_cycles = dwell_cycles_f.astype(np.int64)

    # Blocks: dwell 0, move 0, dwell 1, move 1, ..., dwell K-1. Every per-sample
    # quantity is a per-block value repeated over the block's samples; a dwell
    # is a "move" of zero length along a zero direction.
    n_blocks = 2 * n_wp - 1
    blocks = np.zeros(n_blocks, dtype=np.int64)
    blocks[0::2] = dwell_cycles
    blocks[1::2] = cycles
    n = 1 + int(blocks.sum())
    block_end = np.cumsum(blocks)  # sample index of each block's last sample
    local_t = (np.arange(1, n) - np.repeat(block_end - blocks, blocks)) / rate

    def per_block(on_dwell: NDArray[Any], on_move: NDArray[Any]) -> NDArray[Any]:
        values = np.empty(n_blocks, dtype=np.result_type(on_dwell, on_move))
        values[0::2], values[1::2] = on_dwell, on_move
        return np.repeat(values, blocks)

    ones = np.ones(n_wp)
    if not shapes:
        t_accel = cruise / accel
        zeros = 0 * ones  # a dwell is a zero-length trapezoid
        s, sd, sdd = trapezoid_phase_samples(
            local_t,
            per_block(zeros, t_accel),
            per_block(zeros, duration - t_accel),
            per_block(zeros, cruise),
            per_block(zeros, accel),
        )
    else:  # one vectorized evaluation per segment
        s, sd, sdd = (np.zeros(n - 1) for _ in range(3))
        for k, shape in enumerate(shapes):
            span = slice(int(block_end[2 * k]), int(block_end[2 * k + 1]))
            s[span], sd[span], sdd[span] = TimeScaled(shape, float(duration[k])).evaluate(
                local_t[span]
            )
    pos = np.empty((2, n))
    vel = np.zeros((2, n))
    acc = np.zeros((2, n))
    for axis in (0, 1):  # x then y
        start_xy = per_block(points[:, axis], points[:-1, axis])
        dir_xy = per_block(0 * ones, direction[:, axis])
        pos[axis, 0] = points[0, axis]
        np.multiply(s, dir_xy, out=pos[axis, 1:])
        pos[axis, 1:] += start_xy
        np.multiply(sd, dir_xy, out=vel[axis, 1:])
        np.multiply(sdd, dir_xy, out=acc[axis, 1:])
    seg_last = block_end[1::2]
    pos[:, seg_last] = points[1:].T  # exactly on the waypoint, not B1 + D n rounded
    vel[:, seg_last] = 0.0  # and exactly at rest

    wp_range = np.arange(n_wp, dtype=np.int64)
    seg_range = np.arange(n_wp - 1, dtype=np.int64)
    waypoint_index = np.concatenate([[0], per_block(wp_range, -1 + 0 * seg_range)])
    waypoint_index[seg_last] = wp_range[1:]
    n_seg = n_wp - 1
    segment_index = np.concatenate([[0], per_block(np.clip(wp_range - 1, 0, None), seg_range)])
    if n_seg == 0:
        segment_index[:] = -1
    arrival = np.concatenate([[0], seg_last])
    departure = block_end[0::2]

    with np.errstate(divide="ignore", invalid="ignore"):
        lengths, speeds, accels, ux, uy = cable_state(robot, pos[0], pos[1], vel, acc)
        tension = tensions_from_geometry(robot, ux, uy, acc)
    position, velocity, accel_xy = pos.T, vel.T, acc.T

    t_s = np.arange(n) / rate
    if n_seg:  # peaks per segment from the samples, whatever the profile kind
        first = block_end[0::2][:-1]
        peak_speed = np.maximum.reduceat(np.abs(sd), first)
        peak_accel = np.maximum.reduceat(np.abs(sdd), first)
    start_time = t_s[block_end[0::2][:-1]] if n_seg else np.zeros(0)
    segments = [
        Segment(
            index=i,
            start_mm=(float(points[i, 0]), float(points[i, 1])),
            end_mm=(float(points[i + 1, 0]), float(points[i + 1, 1])),
            length_mm=float(length[i]),
            start_time_s=float(start_time[i]),
            duration_s=float(duration[i]),
            peak_speed_mm_s=float(peak_speed[i]),
            accel_mm_s2=float(peak_accel[i]),
            first_sample=int(block_end[2 * i]),
            last_sample=int(seg_last[i]),
            limited_by=_limited_by(shapes[i], float(duration[i])) if shapes else (),
        )
        for i in range(n_seg)
    ]
    plan = Plan(
        mission=mission,
        robot=robot,
        plan_id=plan_id_for(mission, robot, None if plant is None else plant.station),
        waypoints=waypoints,
        t_s=t_s,
        position_mm=position,
        velocity_mm_s=velocity,
        accel_mm_s2=accel_xy,
        cable_length_mm=lengths.T,
        cable_speed_mm_s=speeds.T,
        cable_accel_mm_s2=accels.T,
        tension_n=tension.T,
        segment_index=segment_index,
        waypoint_index=waypoint_index,
        arrival_sample=arrival,
        departure_sample=departure,
        segments=segments,
        warnings=warnings,
        station=None if plant is None else plant.station,
        targets=targets_of(points, plant),
    )
    violations = check_plan(plan, segment_accel_mm_s2=accel)
    plan.violations.extend(violations)
    if violations and raise_on_violation:
        raise PlanningError(violations, plan)
    return plan
