"""Stations for a list of defects given the plant's way (wall, tube, elevation): the
checked input, and ``propose_stations`` per wall, gathered into one answer."""

from __future__ import annotations

from typing import Any

import numpy as np

from cdpr_core import FieldProblem, InputError, Plant, RobotConfig, propose_stations


def check_defects(plant: Plant, defects: list[dict[str, Any]]) -> list[str]:
    """The wall of each defect (default: the station's); every bad one refused at once,
    naming ``defects.<i>.<field>``."""
    problems: list[FieldProblem] = []
    walls = [d.get("wall") or plant.station.wall for d in defects]
    known = {wall.name: wall for wall in plant.walls}
    names = ", ".join(known)
    for i, (defect, name) in enumerate(zip(defects, walls, strict=True)):
        wall = known.get(name)
        if wall is None:
            problems.append(
                FieldProblem(
                    f"defects.{i}.wall", f"{name!r} is not a wall of {plant.plant} ({names})"
                )
            )
            continue
        tube, elevation = defect["tube"], defect["elevation_mm"]
        if not wall.first_tube_number <= tube <= wall.last_tube_number:
            problems.append(
                FieldProblem(
                    f"defects.{i}.tube",
                    f"tube {tube} is not on the {wall.name} wall: its tubes are numbered "
                    f"{wall.first_tube_number}..{wall.last_tube_number}",
                )
            )
        if not wall.elevation_bottom_mm <= elevation <= wall.elevation_top_mm:
            problems.append(
                FieldProblem(
                    f"defects.{i}.elevation_mm",
                    f"EL {elevation / 1000:.3f} m is off the {wall.name} wall "
                    f"(EL {wall.elevation_bottom_mm / 1000:.3f}.."
                    f"{wall.elevation_top_mm / 1000:.3f} m)",
                )
            )
    if problems:
        raise InputError(problems)
    return walls


def propose(plant: Plant, robot: RobotConfig, defects: list[dict[str, Any]]) -> dict[str, Any]:
    """Few stations reaching every defect, wall by wall: each station with the indices of
    the defects it reaches and their frame x/y there, the count beside a lower bound, and
    the defects no station that keeps the frame on its wall reaches."""
    walls = np.array(check_defects(plant, defects))
    stations: list[dict[str, Any]] = []
    unreached: list[int] = []
    lower_bound = 0
    for name in dict.fromkeys(walls.tolist()):
        rows = np.flatnonzero(walls == name)
        found = propose_stations(
            plant,
            robot,
            name,
            np.array([defects[r]["tube"] for r in rows], dtype=np.int64),
            np.array([defects[r]["elevation_mm"] for r in rows], dtype=np.float64),
            np.array([defects[r].get("across_mm") or 0.0 for r in rows], dtype=np.float64),
        )
        lower_bound += found.lower_bound
        unreached += rows[found.unreached].tolist()
        for k, station in enumerate(found.stations):
            mine = found.defects_at(k)
            stations.append(
                {
                    **station.model_dump(),
                    "defects": rows[mine].tolist(),
                    "x_mm": found.x_mm[mine].tolist(),
                    "y_mm": found.y_mm[mine].tolist(),
                    "current": station == plant.station,
                }
            )
    return {
        "stations": stations,
        "count": len(stations),
        "lower_bound": lower_bound,
        "unreached": unreached,
        "n_defects": len(defects),
    }
