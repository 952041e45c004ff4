"""The robot file's camera block: defaults, footprint, bad input named, dwell vs exposure."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from cdpr_core import (
    CameraSpec,
    InputError,
    Mission,
    MissionFileError,
    RobotConfig,
    exposure_problems,
    plan_mission,
)

from ...conftest import MISSIONS

ROBOT = json.loads((MISSIONS / "robot.json").read_text())


def test_the_default_camera_is_the_data_sheet_one() -> None:
    camera = RobotConfig.load(MISSIONS / "robot.json").camera
    assert (camera.width_px, camera.height_px) == (1280, 960)
    # 2 atan(4.8 mm sensor / (2 * 8 mm lens))
    assert camera.hfov_deg == pytest.approx(math.degrees(2 * math.atan(0.3)), abs=0.01)
    assert camera.footprint_width_mm == pytest.approx(180.0, abs=0.1)
    assert camera.footprint_height_mm == pytest.approx(135.0, abs=0.1)
    assert camera.mm_per_px == pytest.approx(180.0 / 1280, rel=1e-3)
    assert "daA1280-54um" in RobotConfig.load(MISSIONS / "robot.json").notes


def test_an_old_robot_file_without_a_camera_gets_the_default(tmp_path: Path) -> None:
    old = {key: value for key, value in ROBOT.items() if key != "camera"}
    (tmp_path / "robot.json").write_text(json.dumps(old))
    assert RobotConfig.load(tmp_path / "robot.json").camera == CameraSpec()


def test_the_camera_round_trips(tmp_path: Path) -> None:
    robot = RobotConfig(camera=CameraSpec(standoff_mm=250.0, exposure_ms=2.0))
    robot.save(tmp_path / "r.json")
    assert RobotConfig.load(tmp_path / "r.json") == robot


@pytest.mark.parametrize(
    ("camera", "message"),
    [
        ({"width_px": 0}, "camera.width_px: Input should be greater than 0"),
        ({"height_px": -960}, "camera.height_px: Input should be greater than 0"),
        ({"standoff_mm": 0.0}, "camera.standoff_mm: Input should be greater than 0"),
        ({"exposure_ms": -1.0}, "camera.exposure_ms: Input should be greater than 0"),
        ({"hfov_deg": 0.0}, "camera.hfov_deg: Input should be greater than 0"),
        ({"hfov_deg": 180.0}, "camera.hfov_deg: Input should be less than 170"),
        ({"read_noise": -0.5}, "camera.read_noise: Input should be greater than or equal to 0"),
        ({"max_blur_px": 0.0}, "camera.max_blur_px: Input should be greater than 0"),
        ({"width_px": 1280.5}, "camera.width_px: Input should be a valid integer"),
        ({"focal_mm": 8.0}, "camera.focal_mm: Extra inputs are not permitted"),
        ({"standoff_mm": 4000.0}, r"camera: .*footprint 2400 x 1800 mm .* larger than the 2000"),
        ({"hfov_deg": 160.0}, r"camera: .*footprint .* larger than the 2000 x 1500 mm frame"),
    ],
)
def test_a_bad_camera_is_refused_at_load_naming_the_field(
    tmp_path: Path, camera: dict[str, object], message: str
) -> None:
    path = tmp_path / "robot.json"
    path.write_text(json.dumps({**ROBOT, "camera": {**ROBOT["camera"], **camera}}))
    with pytest.raises(MissionFileError, match=message):
        RobotConfig.load(path)


def test_a_dwell_shorter_than_the_exposure_is_named() -> None:
    mission = Mission.model_validate(
        {
            "name": "m",
            "waypoints": [
                {"x_mm": 500, "y_mm": 800, "dwell_s": 0.002},
                {"x_mm": 900, "y_mm": 800},  # passed through: no picture, no problem
                {"x_mm": 900, "y_mm": 900, "dwell_s": 1.0},
            ],
            "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 400},
        }
    )
    problems = exposure_problems(mission, RobotConfig())
    assert [p.field for p in problems] == ["waypoints.0.dwell_s"]
    assert "2 ms is shorter than the camera's exposure of 5 ms" in problems[0].reason
    assert exposure_problems(mission, RobotConfig(camera=CameraSpec(exposure_ms=1.0))) == []


def test_the_planner_refuses_a_dwell_shorter_than_the_exposure() -> None:
    mission = Mission.model_validate(
        {
            "name": "m",
            "waypoints": [
                {"x_mm": 500, "y_mm": 800, "dwell_s": 1.0},
                {"x_mm": 900, "y_mm": 800, "dwell_s": 0.003},
            ],
            "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 400},
        }
    )
    with pytest.raises(InputError, match=r"waypoints\.1\.dwell_s: the dwell of 3 ms") as caught:
        plan_mission(mission, RobotConfig())
    assert [p.field for p in caught.value.problems] == ["waypoints.1.dwell_s"]
