"""Geometry of the boiler wall and the robot, built with numpy (no viser here).

The tubes are the plant's (``app.scene.plant_layout`` places them from the plant file).
Everything is in wall millimetres (x right, y up, z out of the wall towards the viewer);
``app.scene.units`` converts to scene units. The membrane wall is a row of vertical tubes
whose crowns sit ``TUBE_CLEARANCE_MM`` behind the plane z = 0 in which the platform and its
cables move and in which clicks are intersected.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from app.scene.colors import INFEASIBLE_RGBA, margin_colors
from cdpr_core import RobotConfig, Wall, WorkspaceMap

Array = NDArray[np.float64]

TUBE_CLEARANCE_MM = 15.0  # gap between the tube crowns and the cable plane
WALL_BORDER_MM = 250.0  # the click target reaches half this far beyond the frame
TUBE_SEGMENTS = 18


def tube_axis_z_mm(wall: Wall) -> float:
    """z of the tube axes: their crowns are TUBE_CLEARANCE_MM behind the plane z = 0."""
    return -(TUBE_CLEARANCE_MM + wall.tube_od_mm / 2)


def cylinder_mesh(
    radius: float, height: float, segments: int = TUBE_SEGMENTS
) -> tuple[Array, NDArray[np.uint32]]:
    """An open cylinder along +y from 0 to ``height``: vertices (2s, 3), faces (2s, 3)."""
    angle = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([radius * np.sin(angle), np.zeros(segments), radius * np.cos(angle)], axis=1)
    top = ring + np.array([0.0, height, 0.0])
    vertices = np.concatenate([ring, top])
    i = np.arange(segments)
    j = (i + 1) % segments
    # Counter-clockwise seen from outside, so the outward side is the front.
    faces = np.concatenate(
        [np.stack([i, j, j + segments], axis=1), np.stack([i, j + segments, i + segments], axis=1)]
    ).astype(np.uint32)
    return vertices, faces


def sphere_mesh(
    radius: float, rings: int = 6, sectors: int = 10
) -> tuple[Array, NDArray[np.uint32]]:
    """A UV sphere about the origin, faces wound outwards: vertices (V, 3), faces (F, 3).

    The winding matters beyond looks: a front-side mesh is hit by pointer rays only on
    faces that face the ray, so an inside-out marker would let clicks through to the wall.
    """
    theta = np.linspace(0, np.pi, rings + 1)
    phi = np.linspace(0, 2 * np.pi, sectors, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    vertices = radius * np.stack(
        [np.sin(t) * np.cos(p), np.cos(t), np.sin(t) * np.sin(p)], axis=-1
    ).reshape(-1, 3)
    r, s = np.meshgrid(np.arange(rings), np.arange(sectors), indexing="ij")
    a = (r * sectors + s).ravel()
    b = (r * sectors + (s + 1) % sectors).ravel()
    c, d = a + sectors, b + sectors
    faces = np.concatenate([np.stack([a, b, c], axis=1), np.stack([b, d, c], axis=1)])
    return vertices, faces.astype(np.uint32)


def rectangle_mesh(
    x_min: float, x_max: float, y_min: float, y_max: float, z: float
) -> tuple[Array, NDArray[np.uint32]]:
    """A rectangle in the plane z facing +z: vertices (4, 3), faces (2, 3)."""
    vertices = np.array(
        [[x_min, y_min, z], [x_max, y_min, z], [x_max, y_max, z], [x_min, y_max, z]],
        dtype=np.float64,
    )
    return vertices, np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)


def frame_bars_mm(robot: RobotConfig) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """The frame's four sides as (centre (x, y), size (w, h)) mm; bars are 40 mm square."""
    w, h, t = robot.frame_width_mm, robot.frame_height_mm, 40.0
    return [
        ((w / 2, -t / 2), (w + 2 * t, t)),  # bottom
        ((w / 2, h + t / 2), (w + 2 * t, t)),  # top
        ((-t / 2, h / 2), (t, h)),  # left
        ((w + t / 2, h / 2), (t, h)),  # right
    ]


def cable_segments_mm(robot: RobotConfig, platform_mm: Array) -> Array:
    """Segments from each anchor to the platform, (4, 2, 2) mm, ordered L1..L4."""
    p = np.asarray(platform_mm, dtype=np.float64).reshape(2)
    anchors = robot.anchors_mm
    return np.stack([anchors, np.broadcast_to(p, anchors.shape)], axis=1)


def polyline_segments(points_mm: Array) -> Array:
    """Consecutive points (N, 2) as segments (N - 1, 2, 2); empty for fewer than 2 points."""
    p = np.asarray(points_mm, dtype=np.float64).reshape(-1, 2)
    if p.shape[0] < 2:
        return np.zeros((0, 2, 2))
    return np.stack([p[:-1], p[1:]], axis=1)


def workspace_rgba(workspace: WorkspaceMap) -> tuple[NDArray[np.uint8], float]:
    """The workspace map as an image (ny, nx, 4), bottom row first (as viser draws it), and
    the colour scale's top, N.

    Feasible cells are coloured by their tension margin (0 N at the bottom of the scale,
    the map's 95th percentile at the top); the others are a faint red.
    """
    margin = workspace.tension_margin_n
    feasible = workspace.feasible
    top = float(np.percentile(margin[feasible], 95)) if feasible.any() else 1.0
    top = max(top, 1.0)
    rgba = np.empty((*margin.shape, 4), dtype=np.uint8)
    rgba[..., :3] = margin_colors(margin / top)
    rgba[..., 3] = 150
    rgba[~feasible] = INFEASIBLE_RGBA
    # Rows in the map's order (first row: smallest y). viser's image plane puts an image's
    # first row at its -y edge, the bottom of the wall: flipped here, the map was drawn
    # upside down (a high-margin band at the bottom; clicks refused where it looked fine).
    return rgba, top


def mode_rgba(workspace: WorkspaceMap) -> tuple[NDArray[np.uint8], float, float]:
    """The workspace map shaded by its lowest natural frequency (``lowest_mode_hz``), as an
    image (ny, nx, 4), bottom row first, and the colour scale's bottom and top, Hz.

    The soft places (where the platform sways slowest and longest after a stop) are at the
    dark end of the same scale as the tension margin; bottom and top are the feasible cells'
    5th and 95th percentiles, so one very stiff corner does not flatten the rest.
    """
    hz = workspace.lowest_mode_hz
    feasible = workspace.feasible & np.isfinite(hz)
    low, high = np.percentile(hz[feasible], [5, 95]) if feasible.any() else (0.0, 1.0)
    low, high = float(low), max(float(high), float(low) + 0.1)
    rgba = np.empty((*hz.shape, 4), dtype=np.uint8)
    rgba[..., :3] = margin_colors((hz - low) / (high - low))
    rgba[..., 3] = 150
    rgba[~feasible] = INFEASIBLE_RGBA
    return rgba, low, high  # rows as the map's (see workspace_rgba)
