"""Where things appear: a mark seeded at a wall point lands at the predicted pixel."""

from __future__ import annotations

import numpy as np
import pytest

from app.camera import WallScene, pixel_of, render_capture, render_exposure
from cdpr_core import CameraSpec, Mission, Plant, frame_to_wall

from ...conftest import MISSIONS


def _mark_centre(image: np.ndarray) -> tuple[float, float]:
    """(col, row) centroid of the white pixels: only the mark reaches full scale."""
    rows, cols = np.nonzero(image == 255)
    assert rows.size > 0, "the mark is not in the image"
    return float(cols.mean()), float(rows.mean())


@pytest.mark.parametrize("standoff_mm", [200.0, 300.0, 450.0])
@pytest.mark.parametrize(
    ("pose", "offset"),
    [
        ((1000.0, 1000.0), (0.0, 0.0)),
        ((412.3, 777.7), (31.4, -20.2)),
        ((1650.0, 1210.5), (-55.0, 40.0)),
        ((700.25, 300.75), (12.3, 38.9)),
    ],
)
def test_a_mark_appears_at_the_predicted_pixel(
    bare_scene: WallScene,
    standoff_mm: float,
    pose: tuple[float, float],
    offset: tuple[float, float],
) -> None:
    camera = CameraSpec(standoff_mm=standoff_mm, read_noise=0.0)
    point = (pose[0] + offset[0], pose[1] + offset[1])
    scene = bare_scene.with_marks([point], radius_mm=1.0)
    image, _ = render_capture(scene, camera, [pose], seed=0)
    col, row = _mark_centre(image)
    want_col, want_row = pixel_of(camera, pose, point)
    assert abs(col - want_col) <= 1.0 and abs(row - want_row) <= 1.0
    # And by the formula of the spec, written out: rows grow downwards.
    s = camera.mm_per_px
    assert want_col == pytest.approx(camera.width_px / 2 + offset[0] / s)
    assert want_row == pytest.approx(camera.height_px / 2 - offset[1] / s)


def test_the_wall_moves_the_other_way_when_the_platform_moves(bare_scene: WallScene) -> None:
    camera = CameraSpec(read_noise=0.0)
    point = (1000.0, 1000.0)
    scene = bare_scene.with_marks([point])
    cols = []
    for x in (990.0, 1000.0, 1010.0):
        image, _ = render_capture(scene, camera, [(x, 1000.0)], seed=0)
        cols.append(_mark_centre(image)[0])
    steps = np.diff(cols)
    assert steps == pytest.approx([-10 / camera.mm_per_px] * 2, abs=1.0)


def test_the_tubes_are_where_the_plant_puts_them(plant: Plant, bare_scene: WallScene) -> None:
    """A tube's crown (its brightest column on average) is at its axis, a fin is darker."""
    camera = CameraSpec(read_noise=0.0)
    pose = (1000.0, 700.0)  # tube 79's axis (u = 6000 mm)
    image = render_exposure(bare_scene, camera, [pose])
    profile = image.mean(axis=0)
    centre = camera.width_px // 2
    r_px = plant.station_wall.tube_od_mm / 2 / camera.mm_per_px
    crown = profile[centre - 20 : centre + 21].mean()
    fin_u = plant.station_wall.tube_pitch_mm / 2 / camera.mm_per_px  # half a pitch away
    fin = profile[int(centre + fin_u) - 5 : int(centre + fin_u) + 5].mean()
    flank = profile[int(centre + 0.97 * r_px)]
    assert crown > fin > flank  # lit crown, flat darker fin, dark tangent flank
    assert float(frame_to_wall(plant, *pose).across_mm) == pytest.approx(0.0, abs=1e-9)


def test_the_demo_defects_are_at_the_paper_waypoints(plant: Plant, demo_scene: WallScene) -> None:
    mission = Mission.load(MISSIONS / "paper_example.json")
    camera = CameraSpec(read_noise=0.0)
    bare = WallScene(plant=plant, look=demo_scene.look)  # same wall, no defects
    for index, waypoint in enumerate(mission.waypoints):
        pose = (waypoint.x_mm, waypoint.y_mm)
        image, capture = render_capture(demo_scene, camera, [pose], seed=0)
        ids = [
            d
            for d, f in zip(demo_scene.defect_ids, demo_scene.features, strict=False)
            if abs(f.u_mm - plant.station.frame_origin_u_mm - pose[0]) < 1e-3
            and abs(f.e_mm - plant.station.frame_origin_elevation_mm - pose[1]) < 1e-3
        ]
        assert len(ids) == 1, f"waypoint {index} has no defect of its own"
        assert ids[0] in capture.defects_in_view
        plain, _ = render_capture(bare, camera, [pose], seed=0)
        changed = np.abs(image.astype(int) - plain.astype(int)) > 8
        rows, cols = np.nonzero(changed)
        # The defect is drawn round the image centre (within its size).
        assert changed[430:531, 560:721].any(), f"waypoint {index}: nothing drawn at the centre"
        assert rows.size > 50


def test_the_capture_records_its_footprint(plant: Plant, demo_scene: WallScene) -> None:
    camera = CameraSpec()
    _, capture = render_capture(
        demo_scene, camera, [(1000.0, 700.0)], seed=1, estimate_mm=(1000.3, 699.6)
    )
    x0, y0, x1, y1 = capture.footprint_frame_mm
    assert (x1 - x0, y1 - y0) == pytest.approx(
        (camera.footprint_width_mm, camera.footprint_height_mm)
    )
    assert capture.tubes == (78, 79, 80)
    assert capture.elevation_mm == pytest.approx((32200 - 67.5, 32200 + 67.5), abs=0.1)
    assert capture.place == "rear · tube 79 · EL 32.200 m"
    assert capture.defects_in_view == ("D4", "D7")
    assert capture.position_error_mm == pytest.approx(0.5)
    assert capture.to_dict()["tubes"] == (78, 79, 80)


def test_a_wall_numbered_right_to_left_is_drawn_from_its_own_numbers(plant: Plant) -> None:
    from cdpr_core import RobotConfig, Station, wall_to_frame_mm

    robot = RobotConfig.load(MISSIONS / "robot.json")
    left = plant.with_station(
        Station(wall="left", frame_origin_u_mm=3000.0, frame_origin_elevation_mm=31500.0), robot
    )
    scene = WallScene.load(left, MISSIONS / "wall_defects.json")
    assert scene.features == () and scene.look.weld_elevations_mm == (32200.0,)
    camera = CameraSpec(read_noise=0.0)
    pose = wall_to_frame_mm(left, "left", 60, 32300.0)
    image, capture = render_capture(scene, camera, [tuple(pose)], seed=0)
    assert capture.place == "left · tube 60 · EL 32.300 m" and capture.tubes == (59, 60, 61)
    profile = image.mean(axis=0)
    half_pitch_px = int(38.1 / camera.mm_per_px)
    assert profile[630:651].mean() > profile[640 + half_pitch_px] + 30  # crown, then fin


def test_a_station_move_moves_what_the_camera_sees(
    demo_scene: WallScene, camera: CameraSpec
) -> None:
    """The frame moved 500 mm right and 200 mm up the wall: the same wall place is now at
    a frame point 500 mm left and 200 mm down, and the picture of it is the same picture
    (same seed); at the old frame point the camera sees other tubes."""

    station = demo_scene.plant.station
    moved = demo_scene.plant.model_copy(
        update={
            "station": station.model_copy(
                update={
                    "frame_origin_u_mm": station.frame_origin_u_mm + 500,
                    "frame_origin_elevation_mm": station.frame_origin_elevation_mm + 200,
                }
            )
        }
    )
    there = demo_scene.at(moved)
    assert demo_scene.at(demo_scene.plant) is demo_scene
    before, seen_before = render_capture(demo_scene, camera, [[1000.0, 700.0]], seed=5)
    after, seen_after = render_capture(there, camera, [[500.0, 500.0]], seed=5)
    assert np.array_equal(before, after)
    assert seen_after.tubes == seen_before.tubes
    elsewhere, _ = render_capture(there, camera, [[1000.0, 700.0]], seed=5)
    assert np.abs(elsewhere.astype(int) - before.astype(int)).mean() > 5
