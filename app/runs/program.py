"""What a run streams to the drive: slices of plans, one after another.

A run's program is the approach (when the platform is not at the mission's start), then
the mission exactly as previewed; after a pause in the middle of a segment, a rejoin leg
from where the platform stopped to the end of that segment, then the rest. Legs are
planned by the same planner with the same checks as the mission (``plan_leg``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from app.errors import ConflictError
from cdpr_core import Mission, Plan, PlanningError, ProfileSpec, RobotConfig, Waypoint, plan_mission

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Piece:
    """Samples ``start`` to ``stop`` (exclusive) of ``plan``; kind: approach, mission, rejoin."""

    plan: Plan
    kind: str
    start: int
    stop: int

    @property
    def size(self) -> int:
        return self.stop - self.start


def leg_profile(profile: ProfileSpec, distance_mm: float) -> ProfileSpec:
    """The mission's profile for a leg of ``distance_mm``.

    The equal-thirds acceleration 2 v^2 / D grows without bound on short legs, so there the
    cruise speed is lowered to sqrt(a_max D / 2), which makes it exactly a_max.
    """
    v_max, a_max = profile.v_max_mm_s, profile.a_max_mm_s2
    if profile.kind != "equal_thirds" or v_max is None or a_max is None or distance_mm <= 0:
        return profile
    v = min(v_max, math.sqrt(a_max * distance_mm / 2))
    return profile.model_copy(update={"v_max_mm_s": v})


def plan_leg(
    robot: RobotConfig, mission: Mission, from_mm: Array, to_mm: Array, purpose: str
) -> Plan:
    """A two-waypoint plan from ``from_mm`` to ``to_mm`` with the mission's profile and rate;
    ConflictError in words when the planner finds it infeasible."""
    start = (float(from_mm[0]), float(from_mm[1]))
    end = (float(to_mm[0]), float(to_mm[1]))
    distance = math.hypot(end[0] - start[0], end[1] - start[1])
    leg = Mission(
        name=f"{purpose}: {mission.name}"[:100],
        waypoints=[Waypoint(x_mm=start[0], y_mm=start[1]), Waypoint(x_mm=end[0], y_mm=end[1])],
        profile=leg_profile(mission.profile, distance),
        control_rate_hz=mission.control_rate_hz,
    )
    try:
        return plan_mission(leg, robot)
    except PlanningError as exc:
        first = "; ".join(v.message for v in exc.violations[:3])
        raise ConflictError(
            f"the {purpose} from ({start[0]:.1f}, {start[1]:.1f}) mm to ({end[0]:.1f}, "
            f"{end[1]:.1f}) mm is infeasible: {first}",
            violations=[v.to_dict() for v in exc.violations],
        ) from exc


class Program:
    """An ordered list of pieces, streamed front to back (by the link, app/link/cycle.py);
    offsets count streamed setpoints."""

    def __init__(self, pieces: list[Piece]) -> None:
        self.pieces = [p for p in pieces if p.size > 0]
        sizes = [p.size for p in self.pieces]
        self._starts = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        self.total = int(self._starts[-1])

    def setpoints_mm(self) -> Array:
        """All of the program's setpoints, front to back, (total, 2) mm: what the link streams."""
        blocks = [p.plan.setpoints_mm[p.start : p.stop] for p in self.pieces]
        return np.vstack(blocks) if blocks else np.empty((0, 2))

    def locate(self, offsets: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Piece index and plan sample of each stream offset (all within [0, total))."""
        index = np.searchsorted(self._starts, offsets, side="right") - 1
        starts = np.array([p.start for p in self.pieces], dtype=np.int64)
        return index, starts[index] + offsets - self._starts[index]

    def remainder(
        self, offset: int | None, here_mm: Array, robot: RobotConfig, mission: Mission
    ) -> Program:
        """What is left after the setpoint at ``offset`` ran (None: nothing ran), for the
        platform resting at ``here_mm``: a rejoin leg to the end of the interrupted segment
        when it stopped between waypoints, then the rest of the pieces."""
        if offset is None:
            return Program(list(self.pieces))
        (index,), (sample,) = self.locate(np.array([offset], dtype=np.int64))
        piece = self.pieces[int(index)]
        plan, sample = piece.plan, int(sample)
        rest = self.pieces[int(index) + 1 :]
        if plan.waypoint_index[sample] >= 0:  # resting on a waypoint: carry on from there
            return Program([Piece(plan, piece.kind, sample + 1, piece.stop), *rest])
        segment = plan.segments[int(plan.segment_index[sample])]
        end = segment.last_sample
        target = plan.position_mm[end]
        pieces = []
        if float(np.hypot(*(target - here_mm))) > 1e-6:
            leg = plan_leg(robot, mission, here_mm, target, "rejoin")
            pieces.append(Piece(leg, "rejoin", 1, leg.t_s.size))
        pieces.append(Piece(plan, piece.kind, end + 1, piece.stop))
        return Program([*pieces, *rest])
