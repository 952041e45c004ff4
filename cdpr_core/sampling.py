"""How a mission becomes samples: the stages of ``plan_mission``, each vectorized.

1. ``segment_timing``: per segment its length, direction and profile, each stretched to a
   whole number of control cycles (speed and acceleration only go down); the whole plan's
   sample count is refused here, before anything large is allocated.
2. ``sample_layout``: where every sample falls. Blocks alternate dwell 0, move 0, dwell 1,
   move 1, ..., dwell K-1 after sample 0 (at rest on waypoint 0); every per-sample quantity
   is a per-block value repeated over the block's samples, and each sample knows its
   segment, the waypoint it rests on (else -1) and its time within its block.
3. ``sample_motion``: the path coordinate s(t) and its derivatives at every sample, then the
   platform's position, velocity and acceleration along each segment's straight line, each
   segment's last sample exactly on its waypoint and at rest.

The planner (``cdpr_core.planner``) adds the cables, the tensions and the checks, and names
the segments.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cdpr_core.errors import InputError, PlanTooLargeError
from cdpr_core.jerk_limited import build_s_curve
from cdpr_core.mission import ProfileSpec
from cdpr_core.profiles import (
    Profile,
    TimeScaled,
    Trapezoid,
    equal_thirds_params,
    trapezoid_params,
    trapezoid_phase_samples,
)
from cdpr_core.robot import RobotConfig
from cdpr_core.shaping import shape_segments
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


@dataclass(frozen=True)
class SegmentTiming:
    """Stage 1, per segment (K of them, K + 1 waypoints), after stretching to whole cycles.

    length_mm, cruise_mm_s, accel_mm_s2, duration_s (K,); direction (K, 2) unit vectors;
    move_cycles (K,) and dwell_cycles (K + 1,) control cycles; ``shapes`` one Profile per
    segment, or empty for the closed-form trapezoid kinds (evaluated for all at once).
    """

    length_mm: Array
    direction: Array
    cruise_mm_s: Array
    accel_mm_s2: Array
    duration_s: Array
    move_cycles: IntArray
    dwell_cycles: IntArray
    shapes: list[Profile]


@dataclass(frozen=True)
class SampleLayout:
    """Stage 2: which block, segment and waypoint each of the ``n`` samples belongs to.

    blocks (2 K + 1,) samples per block (dwell, move, ..., dwell); block_end (2 K + 1,) the
    index of each block's last sample; local_t_s (n - 1,) each sample's time within its
    block (sample 0 is before every block); segment_index, waypoint_index (n,);
    arrival_sample (K + 1,) the sample each waypoint is reached, departure_sample (K + 1,)
    the one it is left at (its dwell's last).
    """

    n: int
    blocks: IntArray
    block_end: IntArray
    local_t_s: Array
    segment_index: IntArray
    waypoint_index: IntArray
    arrival_sample: IntArray
    departure_sample: IntArray

    @property
    def segment_last(self) -> IntArray:
        """(K,) the last sample of each move: on its end waypoint."""
        return self.block_end[1::2]

    @property
    def segment_first(self) -> IntArray:
        """(K,) the first sample of each move's block (its dwell's last sample)."""
        return self.block_end[0::2][:-1]

    def per_block(self, on_dwell: NDArray[Any], on_move: NDArray[Any]) -> NDArray[Any]:
        """A per-block value at every sample after sample 0, (n - 1,): ``on_dwell`` (K + 1,)
        on the dwells, ``on_move`` (K,) on the moves."""
        return _per_block(self.blocks, on_dwell, on_move)


def _per_block(blocks: IntArray, on_dwell: NDArray[Any], on_move: NDArray[Any]) -> NDArray[Any]:
    values = np.empty(blocks.size, dtype=np.result_type(on_dwell, on_move))
    values[0::2], values[1::2] = on_dwell, on_move
    return np.repeat(values, blocks)


@dataclass(frozen=True)
class SampleMotion:
    """Stage 3: s, sd, sdd (n - 1,) the path coordinate along each move (mm, mm/s, mm/s^2;
    zero on dwells); position_mm, velocity_mm_s, accel_mm_s2 (2, n), x then y."""

    s_mm: Array
    sd_mm_s: Array
    sdd_mm_s2: Array
    position_mm: Array
    velocity_mm_s: Array
    accel_mm_s2: Array


def cycles_within_budget(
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


def segment_timing(
    profile: ProfileSpec,
    robot: RobotConfig,
    points_mm: Array,
    dwell_s: Array,
    rate_hz: float,
    max_samples: int | None = None,
) -> SegmentTiming:
    """Stage 1: every segment's profile and duration in whole control cycles.

    points_mm (K + 1, 2) the waypoints in frame form; dwell_s (K + 1,) their dwells.
    """
    delta = np.diff(points_mm, axis=0)
    length = np.hypot(delta[:, 0], delta[:, 1])
    direction = delta / length[:, None] if length.size else delta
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
        shapes = generic(profile, robot, points_mm[:-1], points_mm[1:])
        nominal_s = np.array([shape.duration_s for shape in shapes], dtype=np.float64)
        cruise = accel = np.ones_like(length)
    if profile.shaping is not None:  # any kind: its segments convolved with the shaper
        if not shapes:  # trapezoid kinds; cruise and accel stay the base's for the checks
            shapes = [Trapezoid(*row) for row in zip(length.tolist(), cruise, accel, strict=True)]
        shapes = shape_segments(shapes, robot, points_mm[1:], profile.shaping)
        nominal_s = np.array([shape.duration_s for shape in shapes], dtype=np.float64)
    move_cycles, dwell_cycles = cycles_within_budget(nominal_s, dwell_s, rate_hz, max_samples)
    cycles = move_cycles.astype(np.int64)
    stretch = nominal_s / (cycles / rate_hz)
    return SegmentTiming(
        length_mm=length,
        direction=direction,
        cruise_mm_s=cruise * stretch,
        accel_mm_s2=accel * stretch**2,
        duration_s=cycles / rate_hz,
        move_cycles=cycles,
        dwell_cycles=dwell_cycles.astype(np.int64),
        shapes=shapes,
    )


def sample_layout(timing: SegmentTiming, rate_hz: float) -> SampleLayout:
    """Stage 2: the blocks of samples, and each sample's segment, waypoint and block time."""
    n_wp = timing.dwell_cycles.size
    n_seg = n_wp - 1
    blocks = np.zeros(2 * n_wp - 1, dtype=np.int64)
    blocks[0::2] = timing.dwell_cycles
    blocks[1::2] = timing.move_cycles
    n = 1 + int(blocks.sum())
    block_end = np.cumsum(blocks)  # sample index of each block's last sample
    local_t = (np.arange(1, n) - np.repeat(block_end - blocks, blocks)) / rate_hz
    seg_last = block_end[1::2]
    wp_range = np.arange(n_wp, dtype=np.int64)
    seg_range = np.arange(n_seg, dtype=np.int64)
    waypoint_index = np.concatenate([[0], _per_block(blocks, wp_range, -1 + 0 * seg_range)])
    waypoint_index[seg_last] = wp_range[1:]
    on_dwell = np.clip(wp_range - 1, 0, None)  # a dwell counts to the move that reached it
    segment_index = np.concatenate([[0], _per_block(blocks, on_dwell, seg_range)])
    if n_seg == 0:
        segment_index[:] = -1
    return SampleLayout(
        n=n,
        blocks=blocks,
        block_end=block_end,
        local_t_s=local_t,
        segment_index=segment_index,
        waypoint_index=waypoint_index,
        arrival_sample=np.concatenate([[0], seg_last]),
        departure_sample=block_end[0::2],
    )


def _path_samples(timing: SegmentTiming, layout: SampleLayout) -> tuple[Array, Array, Array]:
    """s, sd, sdd (n - 1,) along each move; a dwell is a zero-length trapezoid."""
    if not timing.shapes:
        t_accel = timing.cruise_mm_s / timing.accel_mm_s2
        zeros = np.zeros(timing.dwell_cycles.size)
        return trapezoid_phase_samples(
            layout.local_t_s,
            layout.per_block(zeros, t_accel),
            layout.per_block(zeros, timing.duration_s - t_accel),
            layout.per_block(zeros, timing.cruise_mm_s),
            layout.per_block(zeros, timing.accel_mm_s2),
        )
    s, sd, sdd = (np.zeros(layout.n - 1) for _ in range(3))
    for k, shape in enumerate(timing.shapes):  # one vectorized evaluation per segment
        span = slice(int(layout.block_end[2 * k]), int(layout.block_end[2 * k + 1]))
        s[span], sd[span], sdd[span] = TimeScaled(shape, float(timing.duration_s[k])).evaluate(
            layout.local_t_s[span]
        )
    return s, sd, sdd


def sample_motion(points_mm: Array, timing: SegmentTiming, layout: SampleLayout) -> SampleMotion:
    """Stage 3: the platform's position, velocity and acceleration at every sample."""
    s, sd, sdd = _path_samples(timing, layout)
    n = layout.n
    zeros = np.zeros(points_mm.shape[0])
    pos = np.empty((2, n))
    vel = np.zeros((2, n))
    acc = np.zeros((2, n))
    for axis in (0, 1):  # x then y
        start_xy = layout.per_block(points_mm[:, axis], points_mm[:-1, axis])
        dir_xy = layout.per_block(zeros, timing.direction[:, axis])
        pos[axis, 0] = points_mm[0, axis]
        np.multiply(s, dir_xy, out=pos[axis, 1:])
        pos[axis, 1:] += start_xy
        np.multiply(sd, dir_xy, out=vel[axis, 1:])
        np.multiply(sdd, dir_xy, out=acc[axis, 1:])
    seg_last = layout.segment_last
    pos[:, seg_last] = points_mm[1:].T  # exactly on the waypoint, not B1 + D n rounded
    vel[:, seg_last] = 0.0  # and exactly at rest
    return SampleMotion(s, sd, sdd, pos, vel, acc)
