"""The station's wall around the frame, as the scene draws it (numpy only, no viser).

The plant file places the tubes (``cdpr_core.plant``): the scene draws the wall the frame
stands on to its real extent for ``WALL_AROUND_MM`` on every side of the frame (less where
the wall ends), each tube at its real axis, numbered where a label stays readable and
every fifth tube otherwise, with an elevation scale in metres beside the frame.
Everything is in frame millimetres (x right, y up, P1 at the origin).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from cdpr_core import Plant, RobotConfig, Wall

Array = NDArray[np.float64]

WALL_AROUND_MM = 3000.0  # the wall drawn this far beyond the frame on each side
LABEL_MIN_PX = 28.0  # a tube label needs this much room (three digits and a gap)
ASSUMED_CANVAS_PX = 640.0  # the scene's canvas, narrowest expected, across its view
ELEVATION_STEP_MM = 500.0  # a tick of the elevation scale every half metre
TICK_MM = 60.0


@dataclass(frozen=True)
class WallLayout:
    """What the scene draws of the station's wall, in frame mm.

    ``tube_x_mm`` (n,) axis of every drawn tube, ``tube_numbers`` (n,) their numbers,
    ``labelled`` (n,) which carry a number; ``elevation_y_mm`` (k,) the scale's ticks and
    ``elevation_m`` (k,) their elevations in metres.
    """

    wall: Wall
    x_min: float
    x_max: float
    y_min: float
    y_max: float
    tube_x_mm: Array
    tube_numbers: NDArray[np.int64]
    labelled: NDArray[np.bool_]
    label_every: int
    elevation_y_mm: Array
    elevation_m: Array


def label_every(wall: Wall, robot: RobotConfig, half_span_mm: float) -> int:
    """1 when one tube's pitch gives a label room at the scene's first view, else 5."""
    px_per_mm = ASSUMED_CANVAS_PX / (2 * half_span_mm)
    return 1 if wall.tube_pitch_mm * px_per_mm >= LABEL_MIN_PX else 5


def wall_layout(plant: Plant, robot: RobotConfig, half_span_mm: float) -> WallLayout:
    """The station's wall around the frame, clipped to the wall's own edges."""
    wall, station = plant.station_wall, plant.station
    u0, e0 = station.frame_origin_u_mm, station.frame_origin_elevation_mm
    w, h = robot.frame_width_mm, robot.frame_height_mm
    x_min = max(-WALL_AROUND_MM, -u0)
    x_max = min(w + WALL_AROUND_MM, wall.width_mm - u0)
    y_min = max(-WALL_AROUND_MM, wall.elevation_bottom_mm - e0)
    y_max = min(h + WALL_AROUND_MM, wall.elevation_top_mm - e0)
    index = np.arange(wall.tube_count)
    axis_x = wall._axis_u_of_index(index) - u0
    inside = (axis_x - wall.tube_od_mm / 2 >= x_min) & (axis_x + wall.tube_od_mm / 2 <= x_max)
    numbers = (index + wall.first_tube_number)[inside]
    every = label_every(wall, robot, half_span_mm)
    first_el = math.ceil((e0 + y_min) / ELEVATION_STEP_MM) * ELEVATION_STEP_MM
    elevations = np.arange(first_el, e0 + y_max + 1e-9, ELEVATION_STEP_MM)
    return WallLayout(
        wall=wall,
        x_min=x_min,
        x_max=x_max,
        y_min=y_min,
        y_max=y_max,
        tube_x_mm=axis_x[inside],
        tube_numbers=numbers.astype(np.int64),
        labelled=(numbers % every == 0) if every > 1 else np.ones(numbers.size, dtype=bool),
        label_every=every,
        elevation_y_mm=elevations - e0,
        elevation_m=elevations / 1000,
    )


def elevation_ticks_mm(layout: WallLayout, x_mm: float) -> Array:
    """Short horizontal ticks at the scale's elevations, left of ``x_mm``: (k, 2, 2)."""
    y = layout.elevation_y_mm
    start = np.stack([np.full(y.shape, x_mm - TICK_MM), y], axis=-1)
    end = np.stack([np.full(y.shape, x_mm), y], axis=-1)
    return np.stack([start, end], axis=1)


def frame_outline_mm(robot: RobotConfig) -> Array:
    """The frame's rectangle P1-P2-P3-P4 as four segments (4, 2, 2)."""
    corners = robot.anchors_mm
    return np.stack([corners, np.roll(corners, -1, axis=0)], axis=1)
