"""The plant file, its conversions, the reach of a station and stations for a wall."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cdpr_core import (
    InputError,
    Mission,
    MissionFileError,
    Plant,
    RobotConfig,
    Station,
    check_station,
    describe_point,
    feasible_in_frame,
    frame_to_wall,
    pose_problems,
    propose_stations,
    reach_problem,
    station_problems,
    stations_reaching,
    wall_to_frame_mm,
)

from ..conftest import MISSIONS

PLANT_FILE = MISSIONS / "plant.json"
PLANT_DOC = json.loads(PLANT_FILE.read_text())
ROBOT = RobotConfig.load(MISSIONS / "robot.json")
TOLERANCE_MM = 1e-9


@pytest.fixture
def plant() -> Plant:
    return Plant.load(PLANT_FILE, ROBOT)


def _edited(path: str, value: Any) -> dict[str, Any]:
    """The default plant document with the value at a dotted path replaced."""
    doc = json.loads(json.dumps(PLANT_DOC))
    *parents, last = path.split(".")
    node: Any = doc
    for part in parents:
        node = node[int(part)] if isinstance(node, list) else node[part]
    node[int(last) if isinstance(node, list) else last] = value
    return doc


# --- strategies ------------------------------------------------------------------------


@st.composite
def plants(draw: st.DrawFn) -> Plant:
    """Any valid one-wall plant with its station anywhere on the wall."""
    pitch = draw(st.floats(20, 200))
    od = pitch * draw(st.floats(0.3, 1.0))
    count = draw(st.integers(1, 400))
    axis = od / 2 + draw(st.floats(0, 500))
    width = axis + (count - 1) * pitch + od / 2 + draw(st.floats(0, 500))
    bottom = draw(st.floats(-10_000, 50_000))
    top = bottom + draw(st.floats(2_000, 60_000))
    wall = {
        "name": "rear",
        "width_mm": width,
        "tube_count": count,
        "tube_pitch_mm": pitch,
        "tube_od_mm": od,
        "first_tube_number": draw(st.integers(0, 500)),
        "numbering": draw(st.sampled_from(["left_to_right", "right_to_left"])),
        "tube_1_axis_u_mm": axis,
        "elevation_bottom_mm": bottom,
        "elevation_top_mm": top,
    }
    station = {
        "wall": "rear",
        "frame_origin_u_mm": draw(st.floats(0, width)),
        "frame_origin_elevation_mm": draw(st.floats(bottom, top)),
    }
    return Plant.model_validate({"plant": "p", "walls": [wall], "station": station})


def _fractions(size: int) -> st.SearchStrategy[list[float]]:
    return st.lists(st.floats(0, 1), min_size=size, max_size=size)


# --- conversions: properties -----------------------------------------------------------


@given(plants(), st.data())
def test_wall_to_frame_and_back_is_the_same_tube_across_and_elevation(
    plant: Plant, data: st.DataObject
) -> None:
    wall = plant.walls[0]
    n = data.draw(st.integers(1, 20))
    index = np.array(
        data.draw(st.lists(st.integers(0, wall.tube_count - 1), min_size=n, max_size=n))
    )
    tubes = wall.first_tube_number + index
    elevation = wall.elevation_bottom_mm + np.array(data.draw(_fractions(n))) * (
        wall.elevation_top_mm - wall.elevation_bottom_mm
    )
    # Strictly less than half a pitch either side: beyond, another tube is nearer.
    across = (np.array(data.draw(_fractions(n))) - 0.5) * 0.999 * wall.tube_pitch_mm
    xy = wall_to_frame_mm(plant, "rear", tubes, elevation, across)
    assert xy.shape == (n, 2)
    back = frame_to_wall(plant, xy[:, 0], xy[:, 1])
    assert back.wall == "rear"
    assert back.tube.tolist() == tubes.tolist()
    np.testing.assert_allclose(back.across_mm, across, rtol=0, atol=TOLERANCE_MM)
    np.testing.assert_allclose(back.elevation_mm, elevation, rtol=0, atol=TOLERANCE_MM)
    assert back.on_tube.tolist() == (np.abs(across) <= wall.tube_od_mm / 2).tolist()
    # Across the outermost tubes a point can lie beyond the wall's edge: then it is off it.
    u = wall.tube_axis_u_mm(tubes) + across
    clear = (np.abs(u) > 1e-6) & (np.abs(u - wall.width_mm) > 1e-6)
    inside = (u >= 0) & (u <= wall.width_mm)
    assert (back.on_wall == inside)[clear].all()


@given(plants(), st.data())
def test_frame_to_wall_and_back_is_the_same_frame_point(plant: Plant, data: st.DataObject) -> None:
    wall, station = plant.walls[0], plant.station
    n = data.draw(st.integers(1, 20))
    u = np.array(data.draw(_fractions(n))) * wall.width_mm
    elevation = wall.elevation_bottom_mm + np.array(data.draw(_fractions(n))) * (
        wall.elevation_top_mm - wall.elevation_bottom_mm
    )
    x, y = u - station.frame_origin_u_mm, elevation - station.frame_origin_elevation_mm
    point = frame_to_wall(plant, x, y)
    xy = wall_to_frame_mm(plant, "rear", point.tube, point.elevation_mm, point.across_mm)
    np.testing.assert_allclose(xy, np.stack([x, y], axis=-1), rtol=0, atol=TOLERANCE_MM)
    # Between the outermost axes the nearest tube is at most half a pitch away.
    ends = wall.tube_axis_u_mm([wall.first_tube_number, wall.last_tube_number])
    between = (u >= ends.min()) & (u <= ends.max())
    assert (np.abs(point.across_mm[between]) <= wall.tube_pitch_mm / 2 + 1e-9).all()
    fin = point.fin_tubes
    assert ((fin[..., 1] - fin[..., 0]) <= 1).all()
    assert ((fin == point.tube[..., None]).any(axis=-1)).all()


@given(plants())
def test_the_next_tube_is_one_pitch_along_u_in_the_numbering_direction(plant: Plant) -> None:
    wall = plant.walls[0]
    tubes = np.arange(wall.first_tube_number, wall.last_tube_number + 1)
    x = wall_to_frame_mm(plant, "rear", tubes, wall.elevation_bottom_mm)[:, 0]
    step = 1.0 if wall.numbering == "left_to_right" else -1.0
    np.testing.assert_allclose(
        np.diff(x), step * wall.tube_pitch_mm, rtol=0, atol=1e-9 * max(1.0, wall.width_mm / 1e3)
    )
    # The first-numbered tube sits tube_1_axis_u_mm from the edge the numbering starts at.
    u_first = x[0] + plant.station.frame_origin_u_mm
    from_edge = u_first if step > 0 else wall.width_mm - u_first
    assert from_edge == pytest.approx(wall.tube_1_axis_u_mm, abs=TOLERANCE_MM)


@given(plants(), st.lists(st.floats(0, 1), min_size=2, max_size=30))
def test_elevation_maps_one_to_one_to_y(plant: Plant, fractions: list[float]) -> None:
    wall, station = plant.walls[0], plant.station
    elevation = wall.elevation_bottom_mm + np.sort(fractions) * (
        wall.elevation_top_mm - wall.elevation_bottom_mm
    )
    y = wall_to_frame_mm(plant, "rear", wall.first_tube_number, elevation)[:, 1]
    np.testing.assert_allclose(
        y, elevation - station.frame_origin_elevation_mm, rtol=0, atol=TOLERANCE_MM
    )
    assert (np.diff(y) >= 0).all()  # ordered as the elevations
    back = frame_to_wall(plant, 0.0, y).elevation_mm
    np.testing.assert_allclose(back, elevation, rtol=0, atol=TOLERANCE_MM)


def test_conversions_broadcast_over_leading_axes(plant: Plant) -> None:
    tubes = np.array([[70], [80], [90]])  # (3, 1)
    elevation = np.linspace(32_000, 32_900, 4)  # (4,)
    xy = wall_to_frame_mm(plant, "rear", tubes, elevation, across_mm=10.0)
    assert xy.shape == (3, 4, 2)
    point = frame_to_wall(plant, xy[..., 0], xy[..., 1])
    assert point.tube.shape == (3, 4) and point.fin_tubes.shape == (3, 4, 2)
    assert (point.tube == tubes).all()
    np.testing.assert_allclose(point.across_mm, 10.0, atol=TOLERANCE_MM)


# --- the default file ------------------------------------------------------------------


def test_default_plant_file_loads_with_its_assumptions(plant: Plant) -> None:
    assert plant.plant == "Unit 2 boiler" and plant.schema_version == 1
    assert [w.name for w in plant.walls] == ["rear", "left"]
    assert plant.station.wall == "rear"
    assert "ASSUMPTION" in plant.notes
    assert station_problems(plant, ROBOT) == []


def test_the_paper_example_lies_inside_the_default_station(plant: Plant) -> None:
    mission = Mission.load(MISSIONS / "paper_example.json")
    x = np.array([w.x_mm for w in mission.waypoints])
    y = np.array([w.y_mm for w in mission.waypoints])
    point = frame_to_wall(plant, x, y)
    assert point.on_wall.all()
    assert feasible_in_frame(ROBOT, np.stack([x, y], axis=-1)).all()
    for tube, elevation, across in zip(
        point.tube, point.elevation_mm, point.across_mm, strict=True
    ):
        assert reach_problem(plant, ROBOT, "rear", int(tube), elevation, across) is None


def test_plant_round_trips_through_an_atomic_save(tmp_path: Path, plant: Plant) -> None:
    plant.save(tmp_path / "plant.json")
    assert Plant.load(tmp_path / "plant.json") == plant
    assert [p.name for p in tmp_path.iterdir()] == ["plant.json"]  # no temporary left behind


# --- bad files -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        ("station.wall", "front", r"station: .*wall 'front' is not a wall of this plant"),
        (
            "walls.0.numbering",
            "clockwise",
            r"walls\.0\.numbering: Input should be 'left_to_right' or 'right_to_left'",
        ),
        (
            "walls.0.tube_1_axis_u_mm",
            10.0,
            r"walls\.0\.tube_1_axis_u_mm: .*less than half tube_od_mm",
        ),
        ("walls.0.tube_1_axis_u_mm", 200.0, r"walls\.0\.tube_1_axis_u_mm: .*past width_mm"),
        ("walls.0.width_mm", 11_000.0, r"walls\.0\.tube_1_axis_u_mm: .*past width_mm \(11000"),
        (
            "walls.0.tube_count",
            200,
            r"walls\.0\.tube_1_axis_u_mm: Value error, 200 tubes .* past width_mm",
        ),
        ("walls.0.tube_od_mm", 80.0, r"walls\.0\.tube_od_mm: .*tubes would overlap"),
        (
            "walls.0.elevation_top_mm",
            8000.0,
            r"walls\.0\.elevation_top_mm: .*must be above elevation_bottom_mm",
        ),
        ("walls.1.elevation_bottom_mm", 50_000.0, r"walls\.1\.elevation_top_mm: .*must be above"),
        ("schema_version", 2, r"schema_version: .*version 2 is newer .* update the console"),
        ("schema_version", 0, r"schema_version: .*not a known plant format"),
        ("walls.1.name", "rear", r"walls: .*wall names must be unique: 'rear' twice"),
        ("walls", [], r"walls: List should have at least 1 item"),
        ("walls.0.tube_count", 12.5, r"walls\.0\.tube_count: Input should be a valid integer"),
        ("walls.0.width_mm", "wide", r"walls\.0\.width_mm: Input should be a valid number"),
        ("station.frame_origin_u_mm", -5.0, r"station: .*frame_origin_u_mm .* puts P1 off"),
        (
            "station.frame_origin_elevation_mm",
            60_000.0,
            r"station: .*frame_origin_elevation_mm .* puts P1 off",
        ),
        ("plant", "  ", r"plant: Value error, must not be blank"),
    ],
)
def test_a_bad_plant_file_is_refused_naming_the_field(
    tmp_path: Path, path: str, value: Any, message: str
) -> None:
    target = tmp_path / "plant.json"
    target.write_text(json.dumps(_edited(path, value)))
    with pytest.raises(MissionFileError, match=message):
        Plant.load(target)


@pytest.mark.parametrize(
    ("raw", "message"),
    [
        (b'{"plant": "x"', "Invalid JSON"),
        (b"", "the file is empty"),
        (PLANT_FILE.read_bytes().replace(b'"width_mm": 12000.0', b'"width_mm": 1e400'), "finite"),
        (
            PLANT_FILE.read_bytes().replace(b'"numbering"', b'"colour": "red", "numbering"', 1),
            r"walls\.0\.colour: Extra inputs are not permitted",
        ),
    ],
)
def test_hand_edited_plant_nonsense_is_refused_in_words(
    tmp_path: Path, raw: bytes, message: str
) -> None:
    target = tmp_path / "plant.json"
    target.write_bytes(raw)
    with pytest.raises(MissionFileError, match=message):
        Plant.load(target)


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        (
            "station.frame_origin_u_mm",
            11_000.0,
            r"station\.frame_origin_u_mm: the 2000 mm wide frame at 11000 mm reaches u = 13000 mm, "
            r"1000 mm past the rear wall's right edge \(width_mm 12000\); at most 10000 mm",
        ),
        (
            "station.frame_origin_elevation_mm",
            47_000.0,
            r"station\.frame_origin_elevation_mm: the 1500 mm high frame at 47000 mm reaches "
            r"EL 48\.500 m, 500 mm above the rear wall's top",
        ),
    ],
)
def test_a_station_whose_frame_sticks_out_of_the_wall_is_refused(
    tmp_path: Path, path: str, value: float, message: str
) -> None:
    target = tmp_path / "plant.json"
    target.write_text(json.dumps(_edited(path, value)))
    Plant.load(target)  # P1 is on the wall: without the robot it loads
    with pytest.raises(MissionFileError, match=message):
        Plant.load(target, ROBOT)
    with pytest.raises(InputError, match=message):
        check_station(Plant.load(target), ROBOT)


def test_moving_the_station_is_validated_like_a_file(plant: Plant) -> None:
    moved = plant.with_station(
        Station(wall="left", frame_origin_u_mm=100, frame_origin_elevation_mm=9000), ROBOT
    )
    assert moved.station.wall == "left" and plant.station.wall == "rear"
    with pytest.raises(InputError, match=r"station: .*wall 'front' is not a wall"):
        plant.with_station(
            Station(wall="front", frame_origin_u_mm=0, frame_origin_elevation_mm=9000)
        )
    with pytest.raises(InputError, match=r"station\.frame_origin_u_mm: .*past the left wall"):
        plant.with_station(
            Station(wall="left", frame_origin_u_mm=8000, frame_origin_elevation_mm=9000), ROBOT
        )


# --- bad conversion inputs -------------------------------------------------------------


@pytest.mark.parametrize(
    ("call", "field", "message"),
    [
        (
            lambda p: wall_to_frame_mm(p, "rear", 158, 32_000),
            "tube",
            r"tube 158 is not on the rear wall: its tubes are numbered 1\.\.157",
        ),
        (
            lambda p: wall_to_frame_mm(p, "rear", [0, 80, 200, 300], 32_000),
            "tube",
            r"tube 0 \(and 2 more\) is not on the rear wall",
        ),
        (
            lambda p: wall_to_frame_mm(p, "front", 80, 32_000),
            "wall",
            r"'front' is not a wall of Unit 2 boiler \(its walls: rear, left\)",
        ),
        (
            lambda p: wall_to_frame_mm(p, "left", 80, 32_000),
            "wall",
            r"the frame stands on the rear wall, not on the left wall",
        ),
        (
            lambda p: wall_to_frame_mm(p, "rear", 87.5, 32_000),
            "tube",
            r"tube numbers are whole numbers, got 87\.5",
        ),
        (
            lambda p: wall_to_frame_mm(p, "rear", 87, 60_000),
            "elevation_mm",
            r"EL 60\.000 m is off the rear wall, which spans EL 8\.000\.\.48\.000 m",
        ),
        (
            lambda p: wall_to_frame_mm(p, "rear", [80, 81], [32e3, 32.1e3, 32.2e3]),
            "tube",
            "shapes do not broadcast",
        ),
        (lambda p: wall_to_frame_mm(p, "rear", 87, 32_000, np.nan), "across_mm", "finite"),
        (lambda p: frame_to_wall(p, np.inf, 0.0), "x_mm", "finite"),
        (lambda p: describe_point(p, 0.0, np.nan), "y_mm", "finite"),
        (
            lambda p: reach_problem(p, ROBOT, "front", 87, 32_000),
            "wall",
            r"'front' is not a wall",
        ),
        (
            lambda p: reach_problem(p, ROBOT, "left", 118, 32_000),
            "tube",
            r"tube 118 is not on the left wall: its tubes are numbered 1\.\.117",
        ),
        (
            lambda p: reach_problem(p, ROBOT, "rear", [80, 81], 32_000),
            "tube",
            r"one target at a time: got shape \(2,\)",
        ),
        (
            lambda p: propose_stations(p, ROBOT, "rear", [80, 900], [32_000, 33_000]),
            "tubes",
            r"tube 900 is not on the rear wall",
        ),
        (
            lambda p: propose_stations(p, ROBOT, "rear", [80], [7_000]),
            "elevations_mm",
            r"EL 7\.000 m is off the rear wall",
        ),
        (lambda p: propose_stations(p, ROBOT, "rear", [], []), "tubes", r"give 1\.\.5000 defects"),
    ],
)
def test_a_bad_conversion_input_is_refused_naming_the_field(
    plant: Plant, call: Any, field: str, message: str
) -> None:
    with pytest.raises(InputError, match=message) as info:
        call(plant)
    assert info.value.field == field


# --- words -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("x_mm", "y_mm", "words"),
    [
        (1000.0, 700.0, "rear · tube 79 · EL 32.200 m"),
        (200.0, 1300.0, "rear · fin between 68 and 69 · EL 32.800 m"),
        (238.0, 1014.0, "rear · tube 69 · EL 32.514 m"),
        (238.0 + 31.75, 1014.0, "rear · tube 69 · EL 32.514 m"),  # the tube's edge is on it
        (238.0 + 31.76, 1014.0, "rear · fin between 69 and 70 · EL 32.514 m"),
        (-4_990.0, 0.0, "rear · beside tube 1, at the wall's edge · EL 31.500 m"),
        (-5_250.0, 0.0, "rear · off the wall, 250 mm left of its left edge · EL 31.500 m"),
        (8_000.0, 0.0, "rear · off the wall, 1.0 m right of its right edge · EL 31.500 m"),
        (1000.0, 17_000.0, "rear · tube 79 · EL 48.500 m (above the wall)"),
    ],
)
def test_a_point_is_described_in_the_plant_s_words(
    plant: Plant, x_mm: float, y_mm: float, words: str
) -> None:
    assert describe_point(plant, x_mm, y_mm) == words


def test_right_to_left_numbering_reads_the_other_way(plant: Plant) -> None:
    left = plant.with_station(
        Station(wall="left", frame_origin_u_mm=0, frame_origin_elevation_mm=9000), ROBOT
    )
    # 117 tubes, tube 1's axis 80.4 mm from the right edge of the 9 m wall: tube 117 at
    # u = 9000 - 80.4 - 116 * 76.2 = 80.4, tube 116 one pitch to its right.
    assert describe_point(left, 80.4, 500.0) == "left · tube 117 · EL 9.500 m"
    assert describe_point(left, 80.4 + 76.2, 500.0) == "left · tube 116 · EL 9.500 m"
    assert describe_point(left, 80.4 + 38.1, 500.0) == "left · fin between 116 and 117 · EL 9.500 m"


# --- reach -----------------------------------------------------------------------------


_STATION_IN_WORDS = re.compile(r"(frame_origin_(?:u|elevation)_mm) = (-?\d+)")


def _move_as_told(plant: Plant, words: str, wall: str | None = None) -> Plant:
    told = {name: float(value) for name, value in _STATION_IN_WORDS.findall(words)}
    assert told, words
    station = {**plant.station.model_dump(), **told}
    if wall is not None:
        station["wall"] = wall
    return plant.with_station(Station.model_validate(station), ROBOT)


def test_a_target_out_of_reach_says_how_far_and_where_to_stand(plant: Plant) -> None:
    words = reach_problem(plant, ROBOT, "rear", 140, 32_500)
    assert words == (
        "tube 140 at EL 32.500 m is 3.8 m right of this station's reach: "
        "a station with frame_origin_u_mm = 8750 reaches it"
    )
    assert reach_problem(_move_as_told(plant, words), ROBOT, "rear", 140, 32_500) is None


def test_a_target_in_the_frame_but_not_holdable_says_why(plant: Plant) -> None:
    words = reach_problem(plant, ROBOT, "rear", 70, 31_550)
    assert words is not None
    assert words.startswith("tube 70 at EL 31.550 m is 50 mm below this station's reach (")
    assert "keep-out band" in words and "frame_origin_elevation_mm = 31450" in words
    assert "frame_origin_u_mm" not in words  # only what changes


def test_a_target_on_another_wall_names_both_walls_and_a_station_there(plant: Plant) -> None:
    words = reach_problem(plant, ROBOT, "left", 12, 20_000, across_mm=-10.0)
    assert words is not None and words.startswith(
        "tube 12 -10 mm across at EL 20.000 m is on the left wall; the frame stands on the "
        "rear wall: a station on the left wall with frame_origin_u_mm = "
    )
    moved = _move_as_told(plant, words, wall="left")
    assert reach_problem(moved, ROBOT, "left", 12, 20_000, across_mm=-10.0) is None


def test_a_tube_no_station_on_the_wall_reaches_is_said_so(plant: Plant) -> None:
    # Tube 1's axis is 56.4 mm from the wall's edge, inside the frame's keep-out band.
    words = reach_problem(plant, ROBOT, "rear", 1, 32_500)
    assert words == (
        "tube 1 at EL 32.500 m is out of reach at this station, and no station that keeps "
        "the frame on the rear wall reaches it"
    )


@settings(max_examples=60)
@given(st.integers(1, 157), st.floats(8_000, 48_000), st.floats(-30, 30))
def test_the_station_the_words_propose_reaches_the_target(
    tube: int, elevation_mm: float, across_mm: float
) -> None:
    plant = Plant.load(PLANT_FILE)
    words = reach_problem(plant, ROBOT, "rear", tube, elevation_mm, across_mm)
    if words is None:
        xy = wall_to_frame_mm(plant, "rear", tube, elevation_mm, across_mm)
        assert pose_problems(ROBOT, *xy) == []
    elif "no station" in words:
        u = plant.walls[0].tube_axis_u_mm(tube) + across_mm
        assert len(stations_reaching(ROBOT, plant.walls[0], float(u), elevation_mm)) == 0
    else:
        moved = _move_as_told(plant, words)
        assert reach_problem(moved, ROBOT, "rear", tube, elevation_mm, across_mm) is None


# --- stations for a whole wall ---------------------------------------------------------


def _check_proposal(plant: Plant, tubes: Any, elevations: Any) -> Any:
    proposal = propose_stations(plant, ROBOT, "rear", tubes, elevations)
    wall = plant.walls[0]
    for k, station in enumerate(proposal.stations):
        assert station_problems(plant, ROBOT, station) == []  # the frame stays on the wall
        members = proposal.defects_at(k)
        assert len(members)  # no empty station
        there = plant.with_station(station)
        xy = wall_to_frame_mm(
            there, "rear", np.asarray(tubes)[members], np.asarray(elevations)[members]
        )
        np.testing.assert_allclose(xy[:, 0], proposal.x_mm[members], atol=1e-6)
        np.testing.assert_allclose(xy[:, 1], proposal.y_mm[members], atol=1e-6)
        for x, y in xy:
            assert pose_problems(ROBOT, x, y) == []  # exactly, not only on the map
    for index in proposal.unreached:  # unreached only where no station on the wall reaches
        u = wall.tube_axis_u_mm(np.asarray(tubes)[index])
        assert (
            len(stations_reaching(ROBOT, wall, float(u), float(np.asarray(elevations)[index]))) == 0
        )
    reached = len(tubes) - len(proposal.unreached)
    assert proposal.count >= proposal.lower_bound >= (1 if reached else 0)
    return proposal


@settings(max_examples=40)
@given(st.lists(st.tuples(st.integers(1, 157), st.floats(8_000, 48_000)), min_size=1, max_size=40))
def test_the_station_proposal_covers_every_defect_and_respects_its_bound(
    defects: list[tuple[int, float]],
) -> None:
    plant = Plant.load(PLANT_FILE)
    tubes, elevations = (list(column) for column in zip(*defects, strict=True))
    _check_proposal(plant, tubes, elevations)


@settings(max_examples=40)
@given(st.lists(st.tuples(st.floats(150, 1850), st.floats(150, 1350)), min_size=1, max_size=30))
def test_defects_all_inside_one_frame_need_one_station(points: list[tuple[float, float]]) -> None:
    plant = Plant.load(PLANT_FILE)
    xy = np.array(points)
    xy = xy[feasible_in_frame(ROBOT, xy)]
    if not len(xy):
        return
    point = frame_to_wall(plant, xy[:, 0], xy[:, 1])
    proposal = propose_stations(
        plant, ROBOT, "rear", point.tube, point.elevation_mm, point.across_mm
    )
    assert proposal.count == 1 and proposal.lower_bound == 1
    assert proposal.stations[0] == plant.station  # the frame need not move
    assert (proposal.assignment == 0).all()


def test_the_paper_example_needs_the_current_station_only(plant: Plant) -> None:
    mission = Mission.load(MISSIONS / "paper_example.json")
    point = frame_to_wall(
        plant, [w.x_mm for w in mission.waypoints], [w.y_mm for w in mission.waypoints]
    )
    proposal = propose_stations(
        plant, ROBOT, "rear", point.tube, point.elevation_mm, point.across_mm
    )
    assert proposal.stations == (plant.station,)
    np.testing.assert_allclose(proposal.x_mm, [w.x_mm for w in mission.waypoints], atol=1e-9)


def test_defects_far_apart_need_a_station_each_and_the_bound_says_so(plant: Plant) -> None:
    tubes, elevations = [10, 60, 110, 150, 60], [10_000, 20_000, 30_000, 46_000, 20_500]
    proposal = _check_proposal(plant, tubes, elevations)
    assert proposal.count == proposal.lower_bound == 4
    assert proposal.assignment[1] == proposal.assignment[4]  # 0.5 m apart: one frame


def test_a_defect_no_station_reaches_is_left_unassigned(plant: Plant) -> None:
    proposal = _check_proposal(plant, [1, 80], [32_000, 32_000])
    assert proposal.unreached.tolist() == [0] and proposal.assignment[0] == -1
    assert np.isnan(proposal.x_mm[0]) and proposal.count == 1


def test_stations_are_proposed_on_a_wall_the_frame_is_not_on(plant: Plant) -> None:
    proposal = propose_stations(plant, ROBOT, "left", [5, 50, 100], [9_000, 30_000, 47_000])
    assert proposal.wall == "left" and {s.wall for s in proposal.stations} == {"left"}
    assert proposal.count == 3 and len(proposal.unreached) == 0


@pytest.mark.parametrize(("tube", "elevation_mm"), [(12, 9_500.0), (80, 20_000.0), (150, 46_000)])
def test_a_lone_defect_gets_a_station_with_room_around_it(
    plant: Plant, tube: int, elevation_mm: float
) -> None:
    proposal = propose_stations(plant, ROBOT, "rear", [tube], [elevation_mm])
    xy = np.array([proposal.x_mm[0], proposal.y_mm[0]])
    # Not at the feasible area's edge, where the greedy's anchor first lands.
    angle = np.linspace(0, 2 * np.pi, 16)
    ring = xy + 300.0 * np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    assert feasible_in_frame(ROBOT, ring).all()
