"""The scene's words for a wall point in the plant's terms, and the way back from a typed
tube and elevation to frame x/y (``cdpr_core.plant`` does the arithmetic)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from app.scene.draft import DraftError
from cdpr_core import CdprError, Mission, Plant, RobotConfig, frame_to_wall, wall_to_frame_mm
from cdpr_core.plant import describe_point, elevation_words
from cdpr_core.targets import resolve_waypoints


def where_words(plant: Plant, x_mm: float, y_mm: float) -> str:
    """'rear · tube 87 · EL 32.514 m', or 'rear · fin between 86 and 87 · EL 32.514 m'."""
    return describe_point(plant, x_mm, y_mm)


def default_label(plant: Plant, x_mm: float, y_mm: float) -> str:
    """A new waypoint's label: 'tube 87 · EL 32.514 m' ('fin 86/87 · ...' on a fin)."""
    point = frame_to_wall(plant, x_mm, y_mm)
    low, high = (int(n) for n in point.fin_tubes)
    tube = f"tube {int(point.tube)}" if bool(point.on_tube) or low == high else f"fin {low}/{high}"
    return f"{tube} · {elevation_words(float(point.elevation_mm))}"


def addresses(plant: Plant, points_mm: Sequence[tuple[float, float]]) -> list[tuple[int, float]]:
    """(nearest tube, elevation in metres) of each frame point, for the waypoint list."""
    if not points_mm:
        return []
    p = np.asarray(points_mm, dtype=np.float64).reshape(-1, 2)
    found = frame_to_wall(plant, p[:, 0], p[:, 1])
    return [(int(t), float(e) / 1000) for t, e in zip(found.tube, found.elevation_mm, strict=True)]


def frame_of(plant: Plant, tube: Any, elevation_m: Any) -> tuple[float, float]:
    """Frame (x, y) mm of a typed tube number and elevation in metres, on the station's
    wall; DraftError in words when the tube or the elevation is not on it."""
    try:
        number = float(tube)
        xy = wall_to_frame_mm(plant, plant.station.wall, number, float(elevation_m) * 1000)
    except (CdprError, TypeError, ValueError) as exc:
        raise DraftError(f"not on the wall: {exc}") from exc
    return float(xy[0]), float(xy[1])


def in_frame_form(mission: Mission, robot: RobotConfig, plant: Plant) -> Mission:
    """The mission with every tube + elevation waypoint resolved to frame x/y (for the
    draft, which edits frame points)."""
    return mission.model_copy(update={"waypoints": resolve_waypoints(mission, robot, plant)})
