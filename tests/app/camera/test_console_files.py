"""The console refuses to start on a bad camera file, naming the field: the ground truth
beside the operator's missions, and the robot file's camera block."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest

from app.main import build_services
from app.settings import Settings
from cdpr_core import MissionFileError

from ...conftest import MISSIONS


def _settings(tmp_path: Path) -> Settings:
    missions = tmp_path / "missions"
    missions.mkdir(exist_ok=True)
    shutil.copy(MISSIONS / "robot.json", missions / "robot.json")
    return Settings(
        data_dir=tmp_path / "data",
        missions_dir=missions,
        api_tokens={"t": "operator"},
        clock="simulated",
        enable_scene=False,
    )


def _defects(**change: Any) -> dict[str, Any]:
    truth = json.loads((MISSIONS / "wall_defects.json").read_text())
    truth["defects"][0].update(change)
    return dict(truth)


@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        ({"kind": "rust"}, "defects.0.kind", "Input should be 'crack'"),
        ({"elevation_mm": 90_000.0}, "defects.0.elevation_mm", "off the rear wall"),
        ({"tube": 400}, "defects.0.tube", "not on the rear wall"),
        ({"size_mm": 0}, "defects.0.size_mm", "greater than 0"),
        ({"size_mm": -3}, "defects.0.size_mm", "greater than 0"),
    ],
)
def test_a_bad_ground_truth_beside_the_missions_stops_the_start(
    tmp_path: Path, change: dict[str, Any], field: str, words: str
) -> None:
    settings = _settings(tmp_path)
    (settings.user_missions_dir / "wall_defects.json").write_text(json.dumps(_defects(**change)))
    with pytest.raises(MissionFileError, match=words) as caught:
        build_services(settings)
    assert field in [p.field for p in caught.value.problems]


@pytest.mark.parametrize(
    ("camera", "field"),
    [
        ({"standoff_mm": 4000}, "camera"),  # the footprint exceeds the frame
        ({"width_px": 0}, "camera.width_px"),
        ({"exposure_ms": -1}, "camera.exposure_ms"),
    ],
)
def test_a_bad_camera_in_the_robot_file_stops_the_start(
    tmp_path: Path, camera: dict[str, Any], field: str
) -> None:
    settings = _settings(tmp_path)
    robot = json.loads((MISSIONS / "robot.json").read_text())
    robot["camera"] = {**robot.get("camera", {}), **camera}
    (settings.user_missions_dir / "robot.json").write_text(json.dumps(robot))
    with pytest.raises(MissionFileError) as caught:
        build_services(settings)
    assert field in [p.field for p in caught.value.problems]
