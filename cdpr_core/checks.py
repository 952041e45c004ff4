"""Every limit checked at every sample of a plan, vectorized; results are Violations.

A violation is one contiguous run of offending samples within one segment,
reported at its worst sample, so a long excursion is one line, not thousands.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from cdpr_core.errors import Violation

if TYPE_CHECKING:
    from cdpr_core.planner import Plan

Array = NDArray[np.float64]


@dataclass(frozen=True)
class _Check:
    quantity: str  # machine name, e.g. "T3_min"
    words: str  # e.g. "T3"
    raw: Array  # (N,) signed values
    limit: float
    bound: Literal["min", "max"]
    unit: str
    absolute: bool = False  # the limit is on |raw|
    limit_source: str = ""  # where the limit comes from, when it is not a robot field as is

    def passes(self) -> bool:
        """Reductions only, no temporaries: the common case of a feasible plan stays cheap.

        Comparisons are written so that NaN fails them.
        """
        tol = 1e-9 * max(abs(self.limit), 1.0)
        if self.bound == "min":
            return bool(self.raw.min() >= self.limit - tol)
        high = bool(self.raw.max() <= self.limit + tol)
        return high and (not self.absolute or bool(self.raw.min() >= -self.limit - tol))

    def values(self) -> Array:
        return np.abs(self.raw) if self.absolute else self.raw


def _edge_distance(plan: Plan) -> Array:
    robot, p = plan.robot, plan.position_mm
    return np.minimum(
        np.minimum(p[:, 0], robot.frame_width_mm - p[:, 0]),
        np.minimum(p[:, 1], robot.frame_height_mm - p[:, 1]),
    )


def _inside_margin(plan: Plan) -> bool:
    robot, p, m = plan.robot, plan.position_mm, plan.robot.edge_margin_mm
    x, y = p[:, 0], p[:, 1]
    return bool(
        x.min() >= m
        and x.max() <= robot.frame_width_mm - m
        and y.min() >= m
        and y.max() <= robot.frame_height_mm - m
    )


def _sample_checks(plan: Plan) -> list[_Check]:
    robot = plan.robot
    speed, accel, tension = plan.cable_speed_mm_s, plan.cable_accel_mm_s2, plan.tension_n
    checks = []
    if not _inside_margin(plan):
        checks.append(
            _Check("edge_margin", "distance to the frame edge", _edge_distance(plan),
                   robot.edge_margin_mm, "min", "mm")
        )  # fmt: skip
    for col, name in ((0, "T2"), (1, "T3")):
        checks.append(_Check(f"{name}_min", name, tension[:, col], robot.tension_min_n, "min", "N"))
        checks.append(_Check(f"{name}_max", name, tension[:, col], robot.tension_max_n, "max", "N"))
    headroom_words = (
        f" (the winch's {robot.cable_accel_max_mm_s2:g} mm/s^2 less the "
        f"{robot.servo_accel_headroom:.0%} servo_accel_headroom)"
        if robot.servo_accel_headroom
        else ""
    )
    for col, name in ((1, "L2"), (2, "L3")):
        checks.append(
            _Check(f"{name}_speed", f"{name} cable speed", speed[:, col],
                   robot.cable_speed_max_mm_s, "max", "mm/s", absolute=True)
        )  # fmt: skip
        checks.append(
            _Check(f"{name}_accel", f"{name} cable acceleration", accel[:, col],
                   robot.planned_cable_accel_max_mm_s2, "max", "mm/s^2", absolute=True,
                   limit_source=headroom_words)
        )  # fmt: skip
    for col, name in ((0, "L1"), (3, "L4")):
        checks.append(
            _Check(f"{name}_speed", f"{name} sensor cable speed", speed[:, col],
                   robot.sensor_speed_max_mm_s, "max", "mm/s", absolute=True)
        )  # fmt: skip
    return checks


def _waypoint_words(plan: Plan, index: int) -> str:
    label = plan.waypoints[index].label
    return f"waypoint {index + 1} ({label!r})" if label else f"waypoint {index + 1}"


def _where(plan: Plan, segment: int) -> str:
    """The segment and the waypoints it joins, numbered from 1 as the scene's table shows
    them, with their labels (``Violation.to_dict`` gives the 0-based indices)."""
    if segment < 0:
        return f"at the start, {_waypoint_words(plan, 0)}"
    return (
        f"segment {segment + 1}, from {_waypoint_words(plan, segment)} "
        f"to {_waypoint_words(plan, segment + 1)}"
    )


def _runs(plan: Plan, check: _Check) -> list[Violation]:
    if check.passes():
        return []
    tol = 1e-9 * max(abs(check.limit), 1.0)
    values = check.values()
    # Negated comparisons so that NaN counts as bad.
    if check.bound == "max":
        idx = np.flatnonzero(~(values <= check.limit + tol))
    else:
        idx = np.flatnonzero(~(values >= check.limit - tol))
    if idx.size == 0:
        return []
    over = values - check.limit if check.bound == "max" else check.limit - values
    excess = np.where(np.isnan(values), np.inf, over)
    seg = plan.segment_index[idx]
    breaks = np.flatnonzero((np.diff(idx) > 1) | (np.diff(seg) != 0)) + 1
    starts = np.concatenate([[0], breaks])
    ends = np.concatenate([breaks, [idx.size]])
    out = []
    for a, b in zip(
        starts.tolist(), ends.tolist(), strict=True
    ):  # one pass per run, not per sample
        run = idx[a:b]
        worst = int(run[np.argmax(excess[run])])
        value = float(values[worst])
        t, (x, y) = float(plan.t_s[worst]), plan.position_mm[worst]
        segment = int(plan.segment_index[worst])
        side = "above the" if check.bound == "max" else "below the"
        kind = "limit" if check.bound == "max" else "minimum"
        if check.quantity == "edge_margin" and value < 0:
            what = f"the platform is {-value:.1f} mm outside the frame"
        elif check.quantity == "edge_margin":
            what = (
                f"the platform comes within {value:.1f} mm of the frame edge, inside the "
                f"{check.limit:g} mm margin"
            )
        else:
            verb = "reaches" if check.bound == "max" else "falls to"
            what = (
                f"{check.words} {verb} {value:.2f} {check.unit}, "
                f"{side} {check.limit:g} {check.unit} {kind}{check.limit_source}"
            )
        message = (
            f"{_where(plan, segment)}: {what}, at t = {t:.3f} s at ({x:.0f}, {y:.0f}) mm"
            f" (from {plan.t_s[run[0]]:.3f} to {plan.t_s[run[-1]]:.3f} s)"
        )
        out.append(
            Violation(
                segment=segment,
                quantity=check.quantity,
                value=value,
                limit=check.limit,
                t_s=t,
                position_mm=(float(x), float(y)),
                t_start_s=float(plan.t_s[run[0]]),
                t_end_s=float(plan.t_s[run[-1]]),
                message=message,
            )
        )
    return out


def _profile_accel(plan: Plan, segment_accel_mm_s2: Array) -> list[Violation]:
    """The equal-thirds acceleration 2 v^2 / D is set by the segment, so check it per segment."""
    profile = plan.mission.profile
    limit = profile.a_max_mm_s2
    if profile.kind != "equal_thirds" or limit is None:  # ProfileSpec requires it there
        return []
    out = []
    for i in np.flatnonzero(segment_accel_mm_s2 > limit * (1 + 1e-9)).tolist():
        seg = plan.segments[i]
        value = float(segment_accel_mm_s2[i])
        out.append(
            Violation(
                segment=i,
                quantity="profile_accel",
                value=value,
                limit=limit,
                t_s=seg.start_time_s,
                position_mm=seg.start_mm,
                t_start_s=seg.start_time_s,
                t_end_s=seg.start_time_s + seg.duration_s,
                message=(
                    f"{_where(plan, i)}: the equal-thirds acceleration 2 v^2 / D = {value:.2f} "
                    f"mm/s^2 over its {seg.length_mm:.1f} mm is above a_max {limit:g} mm/s^2; "
                    "lower v_max, raise a_max or use the trapezoid"
                ),
            )
        )
    return out


def check_plan(plan: Plan, segment_accel_mm_s2: Array) -> list[Violation]:
    """Every violation of the plan, ordered by time."""
    found = _profile_accel(plan, segment_accel_mm_s2)
    for check in _sample_checks(plan):
        found.extend(_runs(plan, check))
    return sorted(found, key=lambda v: (v.t_s, v.quantity))
