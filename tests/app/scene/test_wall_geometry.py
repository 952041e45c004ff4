"""The wall's geometry: tubes one pitch apart, cables to the anchors, the feasible overlay."""

from __future__ import annotations

import numpy as np
import pytest

from app.scene.colors import INFEASIBLE_RGBA, margin_colors, margin_legend_html
from app.scene.plant_layout import label_every, wall_layout
from app.scene.wall_geometry import (
    cable_segments_mm,
    cylinder_mesh,
    polyline_segments,
    sphere_mesh,
    tube_axis_z_mm,
    workspace_rgba,
)
from cdpr_core import Plant, RobotConfig, Station, wall_to_frame_mm, workspace_map

from .conftest import ROOT


def test_tubes_stand_where_the_plant_puts_them_around_the_frame(robot: RobotConfig) -> None:
    plant = Plant.load(ROOT / "missions" / "plant.json", robot)
    layout = wall_layout(plant, robot, half_span_mm=1600.0)
    wall = plant.station_wall
    xs = layout.tube_x_mm
    assert np.diff(xs) == pytest.approx(np.full(xs.size - 1, wall.tube_pitch_mm))
    # Three metres of wall on each side of the 2 m frame, every tube at its real axis.
    assert (layout.x_min, layout.x_max) == (-3000.0, 5000.0)
    assert (layout.y_min, layout.y_max) == (-3000.0, 4500.0)
    expected = wall_to_frame_mm(plant, "rear", layout.tube_numbers, 32_000.0)[:, 0]
    np.testing.assert_allclose(xs, expected, atol=1e-9)
    assert xs[0] - wall.tube_od_mm / 2 >= layout.x_min and xs[-1] + wall.tube_od_mm / 2 <= 5000
    # 76.2 mm at the first view is too narrow for a label on each: every fifth tube.
    assert layout.label_every == 5
    assert set(layout.tube_numbers[layout.labelled] % 5) == {0}
    assert 90 in layout.tube_numbers[layout.labelled].tolist()
    # The elevation scale every half metre, in metres of the plant datum.
    assert layout.elevation_m[0] == 28.5 and layout.elevation_m[-1] == 36.0
    np.testing.assert_allclose(layout.elevation_y_mm, layout.elevation_m * 1000 - 31_500)
    # The tube crowns stay behind the plane the platform moves in.
    assert tube_axis_z_mm(wall) + wall.tube_od_mm / 2 < 0


def test_the_drawn_wall_stops_at_the_wall_edge(robot: RobotConfig) -> None:
    plant = Plant.load(ROOT / "missions" / "plant.json", robot)
    corner = plant.with_station(
        Station(wall="rear", frame_origin_u_mm=1000, frame_origin_elevation_mm=8500), robot
    )
    layout = wall_layout(corner, robot, half_span_mm=1600.0)
    assert (layout.x_min, layout.y_min) == (-1000.0, -500.0)  # the wall's left edge and bottom
    assert layout.tube_numbers[0] == 1  # tube 1 is drawn, at the edge


def test_wide_tubes_each_get_a_number(robot: RobotConfig) -> None:
    plant = Plant.load(ROOT / "missions" / "plant.json", robot)
    wall = plant.station_wall
    assert label_every(wall.model_copy(update={"tube_pitch_mm": 200.0}), robot, 1600.0) == 1


def _outward_fraction(vertices: np.ndarray, faces: np.ndarray, axis_mask: np.ndarray) -> float:
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    normal = np.cross(b - a, c - a)
    centre = (a + b + c) / 3 * axis_mask
    real = np.linalg.norm(normal, axis=1) > 1e-12  # the poles' degenerate triangles
    return float((np.einsum("ij,ij->i", normal, centre) > 0)[real].mean())


def test_meshes_face_outwards_so_pointer_rays_hit_their_near_side() -> None:
    vertices, faces = sphere_mesh(0.02)
    assert _outward_fraction(vertices, faces, np.ones(3)) == 1.0
    vertices, faces = cylinder_mesh(0.03, 2.0)
    assert _outward_fraction(vertices, faces, np.array([1.0, 0.0, 1.0])) == 1.0


def test_the_tube_mesh_is_a_closed_ring_of_quads() -> None:
    vertices, faces = cylinder_mesh(0.03, 2.0, segments=12)
    assert vertices.shape == (24, 3)
    assert faces.shape == (24, 3)
    assert faces.max() == 23
    assert np.hypot(vertices[:, 0], vertices[:, 2]) == pytest.approx(np.full(24, 0.03))


def test_cables_run_from_each_anchor_to_the_platform(robot: RobotConfig) -> None:
    segments = cable_segments_mm(robot, np.array([700.0, 900.0]))
    assert segments.shape == (4, 2, 2)
    assert segments[:, 0].tolist() == robot.anchors_mm.tolist()
    assert (segments[:, 1] == [700.0, 900.0]).all()
    assert polyline_segments(np.zeros((1, 2))).shape == (0, 2, 2)
    assert polyline_segments(np.arange(8.0).reshape(4, 2)).shape == (3, 2, 2)


def test_the_overlay_colours_feasible_cells_and_marks_the_rest(robot: RobotConfig) -> None:
    ws = workspace_map(robot, 50.0)
    rgba, top = workspace_rgba(ws)
    assert rgba.shape == (ws.y_mm.size, ws.x_mm.size, 4)
    assert top > 0
    # Rows as the map's: viser draws an image's first row at the bottom of the wall.
    assert (rgba[~ws.feasible] == INFEASIBLE_RGBA).all()
    assert (rgba[ws.feasible][:, 3] == 150).all()
    assert "0 N" in margin_legend_html(top, 74.0)


def test_the_colour_scale_is_clipped_and_ends_at_its_extremes() -> None:
    ends = margin_colors(np.array([-1.0, 0.0, 1.0, 7.0, np.nan]))
    assert ends[0].tolist() == ends[1].tolist() == ends[4].tolist() == [68, 1, 84]
    assert ends[2].tolist() == ends[3].tolist() == [253, 231, 37]
