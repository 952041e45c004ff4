"""Robot and mission files: round trips, atomic saves, every bad input named."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from cdpr_core import MAX_WAYPOINTS, Mission, MissionFileError, MovedToPlantWarning, RobotConfig

from ..conftest import MISSIONS


def _mission_dict(**overrides: object) -> dict[str, object]:
    base: dict[str, object] = {
        "name": "m",
        "waypoints": [{"x_mm": 500, "y_mm": 800}, {"x_mm": 900, "y_mm": 800, "dwell_s": 1.5}],
        "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 400},
    }
    base.update(overrides)
    return base


def _write(path: Path, content: object) -> Path:
    path.write_text(content if isinstance(content, str) else json.dumps(content))
    return path


def test_default_robot_file_matches_the_documented_defaults() -> None:
    robot = RobotConfig.load(MISSIONS / "robot.json")
    assert robot.frame_width_mm == 2000 and robot.frame_height_mm == 1500
    assert robot.anchors_mm.tolist() == [[0, 0], [0, 1500], [2000, 1500], [2000, 0]]
    assert "ASSUMPTION" in robot.notes


def test_robot_round_trips_through_a_file(tmp_path: Path) -> None:
    robot = RobotConfig(frame_width_mm=2400, platform_mass_kg=3.5)
    robot.save(tmp_path / "r.json")
    assert RobotConfig.load(tmp_path / "r.json") == robot


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"tension_min_n": 50, "tension_max_n": 40}, "tension_min_n .* must be below"),
        ({"edge_margin_mm": 800}, "edge_margin_mm .* leaves no workspace"),
        ({"home_x_mm": 50}, r"home \(50.0, 1000.0\) mm is outside the frame"),
        ({"frame_width_mm": -2000}, "frame_width_mm: Input should be greater than 0"),
        ({"frame_width_mm": "2000"}, "frame_width_mm: Input should be a valid number"),
        ({"frame_wdith_mm": 2000}, "frame_wdith_mm: Extra inputs are not permitted"),
    ],
)
def test_impossible_robot_files_are_refused_in_words(tmp_path, overrides, message) -> None:
    path = _write(tmp_path / "robot.json", {**RobotConfig().model_dump(), **overrides})
    with pytest.raises(MissionFileError, match=message):
        RobotConfig.load(path)


def test_paper_mission_file_loads() -> None:
    mission = Mission.load(MISSIONS / "paper_example.json")
    assert [(w.x_mm, w.y_mm) for w in mission.waypoints] == [
        (200, 1300),
        (1800, 1250),
        (400, 1150),
        (1000, 700),
        (200, 700),
        (200, 1300),
    ]
    assert mission.profile.kind == "equal_thirds" and mission.profile.v_max_mm_s == 200
    assert mission.control_rate_hz == 1000 and mission.schema_version == 1


def test_mission_round_trips_and_absent_version_means_current(tmp_path: Path) -> None:
    mission = Mission.load(_write(tmp_path / "m.json", _mission_dict()))
    assert mission.schema_version == 2  # the current version
    mission.save(tmp_path / "copy.json")
    assert Mission.load(tmp_path / "copy.json") == mission


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ('{"name": "m", "waypoints": [{"x_mm": 1', "Invalid JSON"),
        ("", "the file is empty"),
        (
            '{"name": "m", "waypoints": [{"x_mm": NaN, "y_mm": 1}],'
            ' "profile": {"kind": "trapezoid", "v_max_mm_s": 1, "a_max_mm_s2": 1}}',
            "waypoints.0.x_mm: must be a finite number",
        ),
        (_mission_dict(schema_version=3), "schema_version: .*version 3 is newer than this console"),
        (_mission_dict(schema_version=0), "schema_version: .*not a known mission format"),
        (
            _mission_dict(waypoints=[{"x_mm": 1, "y_mm": 2, "dwell_s": -1}]),
            "waypoints.0.dwell_s: Input should be greater than or equal to 0",
        ),
        (
            _mission_dict(profile={"kind": "zigzag", "v_max_mm_s": 1, "a_max_mm_s2": 1}),
            "profile.kind: Input should be 'trapezoid', 'equal_thirds', "
            "'s_curve' or 'time_optimal'",
        ),
        (
            _mission_dict(profile={"kind": "trapezoid", "v_max_mm_s": 0, "a_max_mm_s2": 1}),
            "profile.v_max_mm_s: Input should be greater than 0",
        ),
        (
            _mission_dict(control_rate_hz=5),
            "control_rate_hz: Input should be greater than or equal to 10",
        ),
        (
            _mission_dict(control_rate_hz=20000),
            "control_rate_hz: Input should be less than or equal to 10000",
        ),
        (
            _mission_dict(waypoints=[{"x_mm": 1, "y_mm": 1}] * (MAX_WAYPOINTS + 1)),
            "waypoints: List should have at most 10000 items",
        ),
        (_mission_dict(waypoints=[]), "waypoints: List should have at least 1 item"),
        (
            _mission_dict(waypoints=[{"x_mm": "12", "y_mm": 1}]),
            "waypoints.0.x_mm: Input should be a valid number",
        ),
        (_mission_dict(name="   "), "name: Value error, must not be blank"),
        (_mission_dict(speed=3), "speed: Extra inputs are not permitted"),
        ([1, 2, 3], "Input should be an object"),
    ],
)
def test_malformed_mission_files_name_the_field(tmp_path, content, message) -> None:
    path = _write(tmp_path / "bad.json", content)
    with pytest.raises(MissionFileError, match=message) as info:
        Mission.load(path)
    assert str(path) in str(info.value)


def test_missing_file_says_so(tmp_path: Path) -> None:
    with pytest.raises(MissionFileError, match="cannot read the file"):
        Mission.load(tmp_path / "nope.json")


def test_save_is_atomic_and_leaves_no_temporary_file(tmp_path: Path, monkeypatch) -> None:
    target = tmp_path / "m.json"
    first = Mission.model_validate(_mission_dict(name="first"))
    first.save(target)

    # A crash in the middle of the write (here: the rename never happens) keeps the old file.
    def crash(*_args: object) -> None:
        raise OSError("power cut")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(OSError, match="power cut"):
        Mission.model_validate(_mission_dict(name="second")).save(target)
    monkeypatch.undo()
    assert Mission.load(target).name == "first"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.json"]


def test_an_old_robot_file_with_the_tubes_loads_and_says_where_they_went(tmp_path) -> None:
    old = {**RobotConfig().model_dump(), "tube_pitch_mm": 76.2, "tube_diameter_mm": 63.5}
    path = _write(tmp_path / "robot.json", old)
    with pytest.warns(MovedToPlantWarning, match=r"plant file .*tube_diameter_mm -> tube_od_mm"):
        robot = RobotConfig.load(path)
    assert robot == RobotConfig()  # ignored: the tubes belong to the wall now


def test_the_paper_example_is_one_copy_the_file() -> None:
    """The schema's example is missions/paper_example.json itself: the paper's loop without
    a dwell (the paper states none; the README's 38.658 s needs none)."""
    from cdpr_core.mission import PAPER_EXAMPLE

    on_disk = json.loads((MISSIONS / "paper_example.json").read_text())
    assert on_disk == PAPER_EXAMPLE
    assert Mission.model_json_schema()["examples"] == [on_disk]
    assert all(w.get("dwell_s", 0) == 0 for w in on_disk["waypoints"])
