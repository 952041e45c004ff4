"""A mission's targets in both forms: frame x/y and the plant's wall, tube, elevation.

A waypoint gives frame ``x_mm``/``y_mm`` or the plant's ``tube`` + ``elevation_mm``
(``cdpr_core.mission``). Planning resolves the tube form once, here, with the plant and
the robot: the tube must be on the wall the frame stands on and the platform must be
able to hold still there at this station; else the refusal says how far off the target
is and where the frame would have to stand (``reach_problem``). Every resolved target
then gets its plant address too (``frame_to_wall``), so plans, runs and reports give
both.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from cdpr_core.errors import FieldProblem, InputError
from cdpr_core.mission import Mission, Waypoint
from cdpr_core.plant import Array, Plant, Station, frame_to_wall
from cdpr_core.robot import RobotConfig
from cdpr_core.stations import feasible_in_frame, reach_problem


@dataclass(frozen=True)
class Target:
    """One resolved waypoint in both forms: frame x/y, and the plant's address of it.

    ``tube`` is the nearest tube, ``across_mm`` the signed offset from its axis (positive
    towards increasing u), ``on_tube`` False on the fin. Without a plant the address
    fields are None.
    """

    x_mm: float
    y_mm: float
    wall: str | None = None
    tube: int | None = None
    across_mm: float | None = None
    elevation_mm: float | None = None
    on_tube: bool | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "x_mm": self.x_mm,
            "y_mm": self.y_mm,
            "wall": self.wall,
            "tube": self.tube,
            "across_mm": self.across_mm,
            "elevation_mm": self.elevation_mm,
            "on_tube": self.on_tube,
        }


def resolve_waypoints(
    mission: Mission, robot: RobotConfig, plant: Plant | None = None
) -> list[Waypoint]:
    """The mission's waypoints, every one in frame form (x_mm, y_mm), in order.

    A tube-form waypoint needs the plant; each is refused with its field named when its
    wall is unknown or not the station's, its tube is off the wall, its elevation is off
    the wall, or the platform cannot hold still there at this station (with words saying
    where the frame would have to stand). Every refusal is raised at once (InputError).
    """
    waypoints = list(mission.waypoints)
    tube_form = [i for i, w in enumerate(waypoints) if w.in_tube_form]
    if not tube_form:
        return waypoints
    if plant is None:
        raise InputError(
            f"waypoint {tube_form[0]} gives a tube and an elevation: planning it needs the "
            "plant file (Plant.load('missions/plant.json'))",
            field=f"waypoints.{tube_form[0]}.tube",
        )
    points, problems = _frame_points(plant, robot, [waypoints[i] for i in tube_form], tube_form)
    if problems:
        raise InputError(problems)
    for i, (x, y) in zip(tube_form, points, strict=True):
        waypoints[i] = Waypoint(
            x_mm=float(x), y_mm=float(y), dwell_s=waypoints[i].dwell_s, label=waypoints[i].label
        )
    return waypoints


def _frame_points(
    plant: Plant, robot: RobotConfig, waypoints: list[Waypoint], indices: list[int]
) -> tuple[Array, list[FieldProblem]]:
    """Frame (x, y) (K, 2) of tube-form waypoints, and every problem found, by field."""
    station = plant.station
    problems: list[FieldProblem] = []
    points = np.full((len(waypoints), 2), np.nan)
    # Vectorized per wall: a mission is almost always on one wall, the station's.
    walls = np.array([w.wall or station.wall for w in waypoints])
    for name in dict.fromkeys(walls.tolist()):
        rows = np.flatnonzero(walls == name)
        given = [waypoints[r] for r in rows]
        where = [f"waypoints.{indices[r]}" for r in rows]
        try:
            wall = plant.wall(name)
        except InputError as exc:
            problems.extend(FieldProblem(f"{w}.wall", exc.problems[0].reason) for w in where)
            continue
        tube = np.array([w.tube for w in given], dtype=np.int64)
        elevation = np.array([w.elevation_mm for w in given], dtype=np.float64)
        across = np.array([w.across_mm or 0.0 for w in given], dtype=np.float64)
        index = tube - wall.first_tube_number
        off_tube = (index < 0) | (index >= wall.tube_count)
        off_el = (elevation < wall.elevation_bottom_mm) | (elevation > wall.elevation_top_mm)
        for k in np.flatnonzero(off_tube):
            problems.append(
                FieldProblem(
                    f"{where[k]}.tube",
                    f"tube {tube[k]} is not on the {wall.name} wall: its tubes are numbered "
                    f"{wall.first_tube_number}..{wall.last_tube_number}",
                )
            )
        for k in np.flatnonzero(off_el):
            problems.append(
                FieldProblem(
                    f"{where[k]}.elevation_mm",
                    f"EL {elevation[k] / 1000:.3f} m is off the {wall.name} wall, which spans "
                    f"EL {wall.elevation_bottom_mm / 1000:.3f}.."
                    f"{wall.elevation_top_mm / 1000:.3f} m",
                )
            )
        good = ~off_tube & ~off_el
        u = wall._axis_u_of_index(np.where(good, index, 0)) + across
        xy = np.stack(
            [u - station.frame_origin_u_mm, elevation - station.frame_origin_elevation_mm], axis=-1
        )
        reachable = good & (name == station.wall)
        reachable[reachable] = feasible_in_frame(robot, xy[reachable])
        # Words only for the few that are off: each searches the wall for a station.
        for k in np.flatnonzero(good & ~reachable):
            words = reach_problem(
                plant, robot, wall.name, int(tube[k]), float(elevation[k]), float(across[k])
            )
            field = "wall" if name != station.wall else "tube"
            problems.append(FieldProblem(f"{where[k]}.{field}", words or "out of reach"))
        points[rows] = xy
    return points, problems


def targets_of(points_mm: Array, plant: Plant | None) -> tuple[Target, ...]:
    """Both forms of every frame point (K, 2): its plant address where a plant is given."""
    if plant is None:
        return tuple(Target(float(x), float(y)) for x, y in points_mm)
    found = frame_to_wall(plant, points_mm[:, 0], points_mm[:, 1])
    return tuple(
        Target(
            x_mm=float(points_mm[k, 0]),
            y_mm=float(points_mm[k, 1]),
            wall=found.wall,
            tube=int(found.tube[k]),
            across_mm=float(found.across_mm[k]),
            elevation_mm=float(found.elevation_mm[k]),
            on_tube=bool(found.on_tube[k]),
        )
        for k in range(len(points_mm))
    )


def station_of(plant: Plant | None) -> Station | None:
    return None if plant is None else plant.station
