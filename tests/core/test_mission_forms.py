"""Mission schema 2: a waypoint in frame x/y or in the plant's tube + elevation, planned once."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cdpr_core import (
    InputError,
    Mission,
    MissionFileError,
    Plant,
    RobotConfig,
    Station,
    plan_mission,
    wall_to_frame_mm,
)

from ..conftest import MISSIONS

ROBOT = RobotConfig.load(MISSIONS / "robot.json")
PLANT = Plant.load(MISSIONS / "plant.json", ROBOT)
PROFILE = {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 400}


def _mission(*waypoints: dict[str, Any], **extra: Any) -> dict[str, Any]:
    return {"name": "m", "waypoints": list(waypoints), "profile": PROFILE, **extra}


def _load(tmp_path: Path, data: dict[str, Any]) -> Mission:
    path = tmp_path / "m.json"
    path.write_text(json.dumps(data))
    return Mission.load(path)


def test_a_tube_waypoint_plans_where_the_plant_puts_that_tube() -> None:
    mission = Mission.model_validate(
        _mission(
            {"tube": 72, "elevation_mm": 32_500, "dwell_s": 1, "label": "crack"},
            {"tube": 80, "elevation_mm": 32_200, "across_mm": 38.1},
        )
    )
    plan = plan_mission(mission, ROBOT, plant=PLANT)
    expected = wall_to_frame_mm(PLANT, "rear", [72, 80], [32_500, 32_200], [0.0, 38.1])
    np.testing.assert_allclose(plan.position_mm[plan.arrival_sample], expected, atol=1e-9)
    first, second = plan.targets
    assert (first.wall, first.tube, first.on_tube) == ("rear", 72, True)
    assert first.elevation_mm == pytest.approx(32_500) and first.across_mm == pytest.approx(0)
    # 38.1 mm is half a pitch: the fin; the nearest tube is 80 or 81, the offset says which.
    assert second.on_tube is False and second.elevation_mm == pytest.approx(32_200)
    assert plan.station == PLANT.station
    assert plan.summary()["targets"][0]["tube"] == 72


def test_an_xy_waypoint_gets_its_plant_address_too() -> None:
    plan = plan_mission(
        Mission.model_validate(
            _mission({"x_mm": 466.6, "y_mm": 1000}, {"x_mm": 1200, "y_mm": 900})
        ),
        ROBOT,
        plant=PLANT,
    )
    assert plan.targets[0].tube == 72 and plan.targets[0].elevation_mm == pytest.approx(32_500)
    assert (plan.targets[0].x_mm, plan.targets[0].y_mm) == (466.6, 1000)


def test_the_plan_id_covers_the_station() -> None:
    mission = Mission.model_validate(
        _mission({"x_mm": 500, "y_mm": 900}, {"x_mm": 900, "y_mm": 900})
    )
    here = plan_mission(mission, ROBOT, plant=PLANT)
    moved = PLANT.with_station(
        Station(wall="rear", frame_origin_u_mm=6000, frame_origin_elevation_mm=31_500), ROBOT
    )
    there = plan_mission(mission, ROBOT, plant=moved)
    assert here.plan_id != there.plan_id
    assert plan_mission(mission, ROBOT, plant=PLANT).plan_id == here.plan_id  # deterministic
    np.testing.assert_array_equal(here.position_mm, there.position_mm)  # frame x/y: same path


def test_a_version_1_file_loads_unchanged(tmp_path: Path) -> None:
    data = json.loads((MISSIONS / "paper_example.json").read_text())
    mission = _load(tmp_path, data)
    assert mission.schema_version == 1
    saved = json.loads(mission.to_json())
    assert saved["schema_version"] == 1 and Mission.model_validate(saved) == mission
    assert [set(w) - {"dwell_s"} for w in saved["waypoints"]] == [
        set(w) for w in data["waypoints"]
    ]  # no tube fields appear in a version 1 file
    assert plan_mission(mission, ROBOT).duration_s == pytest.approx(38.658, abs=1e-3)


@pytest.mark.parametrize(
    ("waypoint", "extra", "says"),
    [
        (
            {"x_mm": 500, "y_mm": 900, "tube": 72, "elevation_mm": 32_500},
            {},
            r"waypoints\.0\.tube: .*this waypoint gives x_mm and y_mm already: give either",
        ),
        (
            {"x_mm": 500, "elevation_mm": 32_500},
            {},
            r"waypoints\.0\.elevation_mm: .*this waypoint gives x_mm already",
        ),
        ({"tube": 72}, {}, r"waypoints\.0: .*elevation_mm is required with tube"),
        ({"x_mm": 500, "y_mm": 900, "wall": "rear"}, {}, r"wall applies to a tube"),
        ({}, {}, r"give where: x_mm and y_mm, or tube and elevation_mm"),
        (
            {"tube": 72, "elevation_mm": 32_500},
            {"schema_version": 1},
            r"waypoints: .*schema_version 1 does not know: set schema_version 2",
        ),
        (
            {"x_mm": 500, "y_mm": 900},
            {"schema_version": 3},
            r"schema_version: .*version 3 is newer than this console understands \(2\)",
        ),
    ],
)
def test_a_bad_waypoint_form_is_refused_naming_the_field(
    tmp_path: Path, waypoint: dict[str, Any], extra: dict[str, Any], says: str
) -> None:
    with pytest.raises(MissionFileError, match=says):
        _load(tmp_path, _mission(waypoint, **extra))


@pytest.mark.parametrize(
    ("waypoint", "says"),
    [
        (
            {"tube": 158, "elevation_mm": 32_500},
            r"waypoints\.0\.tube: tube 158 is not on the rear wall: its tubes are numbered "
            r"1\.\.157",
        ),
        (
            {"tube": 72, "elevation_mm": 32_500, "wall": "front"},
            r"waypoints\.0\.wall: 'front' is not a wall of Unit 2 boiler \(its walls: rear, left\)",
        ),
        (
            {"tube": 72, "elevation_mm": 50_000},
            r"waypoints\.0\.elevation_mm: EL 50\.000 m is off the rear wall",
        ),
        (
            {"tube": 140, "elevation_mm": 32_500},
            r"waypoints\.0\.tube: tube 140 at EL 32\.500 m is 3\.8 m right of this station's "
            r"reach: a station with frame_origin_u_mm = 8750 reaches it",
        ),
        (
            {"tube": 30, "elevation_mm": 20_000, "wall": "left"},
            r"waypoints\.0\.wall: tube 30 at EL 20\.000 m is on the left wall; the frame stands "
            r"on the rear wall: a station on the left wall with frame_origin_u_mm = \d+ and "
            r"frame_origin_elevation_mm = \d+ reaches it",
        ),
    ],
)
def test_a_target_off_the_wall_or_out_of_reach_is_refused_in_words(
    waypoint: dict[str, Any], says: str
) -> None:
    mission = Mission.model_validate(_mission(waypoint, {"x_mm": 1000, "y_mm": 900}))
    with pytest.raises(InputError, match=says):
        plan_mission(mission, ROBOT, plant=PLANT)


def test_every_bad_target_is_reported_at_once() -> None:
    mission = Mission.model_validate(
        _mission({"tube": 0, "elevation_mm": 32_500}, {"tube": 72, "elevation_mm": 1})
    )
    with pytest.raises(InputError) as info:
        plan_mission(mission, ROBOT, plant=PLANT)
    assert [p.field for p in info.value.problems] == [
        "waypoints.0.tube",
        "waypoints.1.elevation_mm",
    ]


def test_a_tube_waypoint_without_the_plant_is_refused_in_words() -> None:
    mission = Mission.model_validate(_mission({"tube": 72, "elevation_mm": 32_500}))
    with pytest.raises(InputError, match=r"waypoints\.0\.tube: .*needs the plant file"):
        plan_mission(mission, ROBOT)


def test_the_command_line_plans_a_tube_mission_with_the_plant(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from cdpr_core.__main__ import main

    path = tmp_path / "m.json"
    path.write_text(
        json.dumps(_mission({"tube": 72, "elevation_mm": 32_400}, {"x_mm": 1381, "y_mm": 1050}))
    )
    plant = ["--robot", str(MISSIONS / "robot.json"), "--plant", str(MISSIONS / "plant.json")]
    assert main([str(path), *plant, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["targets"][0]["tube"] == 72
    path.write_text(
        json.dumps(_mission({"tube": 140, "elevation_mm": 32_400}, {"x_mm": 1381, "y_mm": 1050}))
    )
    assert main([str(path), *plant]) == 2
    assert "a station with frame_origin_u_mm = 8750" in capsys.readouterr().err
