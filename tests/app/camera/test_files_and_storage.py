"""The ground-truth file refused in words, determinism, PNG round trip, safe storage."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from app.camera import (
    CaptureCorruptError,
    CaptureMissingError,
    WallDefects,
    WallScene,
    capture_path,
    decode_png,
    encode_png,
    load_png,
    render_capture,
    store_png,
)
from cdpr_core import CameraSpec, InputError, Mission, MissionFileError, Plant, wall_to_frame_mm

from ...conftest import MISSIONS

TRUTH = json.loads((MISSIONS / "wall_defects.json").read_text())


def _with_defect(tmp_path: Path, **change: object) -> Path:
    edited = json.loads(json.dumps(TRUTH))
    edited["defects"][0].update(change)
    path = tmp_path / "wall_defects.json"
    path.write_text(json.dumps(edited))
    return path


def test_the_default_file_loads_and_its_defects_sit_at_the_paper_waypoints(plant: Plant) -> None:
    truth = WallDefects.load(MISSIONS / "wall_defects.json", plant)
    mission = Mission.load(MISSIONS / "paper_example.json")
    kinds = {d.kind for d in truth.defects}
    assert kinds == {"crack", "pitting", "erosion_flat", "scale_patch", "bulge", "weld_defect"}
    placed = [
        wall_to_frame_mm(plant, d.wall, d.tube, d.elevation_mm, d.across_mm) for d in truth.defects
    ]
    for index, waypoint in enumerate(mission.waypoints):
        at = [p for p in placed if np.hypot(*(p - (waypoint.x_mm, waypoint.y_mm))) < 0.01]
        assert at, f"no defect at waypoint {index}"


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            {"tube": 158},
            r"defects\.0\.tube: tube 158 is not on the rear wall: its tubes are numbered 1\.\.157",
        ),
        ({"tube": 0}, r"defects\.0\.tube: tube 0 is not on the rear wall"),
        ({"elevation_mm": 50000.0}, r"defects\.0\.elevation_mm: EL 50\.000 m is off the rear wall"),
        ({"elevation_mm": 7999.0}, r"defects\.0\.elevation_mm: EL 7\.999 m is off the rear wall"),
        ({"kind": "corrosion"}, r"defects\.0\.kind: Input should be 'crack', 'pitting'"),
        ({"wall": "front"}, r"defects\.0\.wall: 'front' is not a wall of Unit 2 boiler"),
        (
            {"across_mm": 40.0},
            r"defects\.0\.across_mm: 40 mm from tube 69's axis is past half the pitch",
        ),
        ({"size_mm": 0.0}, r"defects\.0\.size_mm: Input should be greater than 0"),
        ({"size_mm": -3.0}, r"defects\.0\.size_mm: Input should be greater than 0"),
        (
            {"kind": "weld_defect"},
            r"defects\.0\.elevation_mm: a weld_defect at 32800 mm is not on a butt weld",
        ),
        ({"tube": "69"}, r"defects\.0\.tube: Input should be a valid integer"),
        ({"colour": "red"}, r"defects\.0\.colour: Extra inputs are not permitted"),
        ({"id": "D2"}, r"defects: Value error, defect ids must be unique: 'D2' twice"),
    ],
)
def test_a_bad_defect_is_refused_at_load_naming_the_field(
    tmp_path: Path, plant: Plant, change: dict[str, object], message: str
) -> None:
    with pytest.raises(MissionFileError, match=message):
        WallDefects.load(_with_defect(tmp_path, **change), plant)


def test_a_weld_off_the_wall_is_named(tmp_path: Path, plant: Plant) -> None:
    edited = {**TRUTH, "butt_welds": [{"wall": "rear", "elevation_mm": 60000.0}], "defects": []}
    path = tmp_path / "w.json"
    path.write_text(json.dumps(edited))
    with pytest.raises(MissionFileError, match=r"butt_welds\.0\.elevation_mm: EL 60\.000 m is off"):
        WallDefects.load(path, plant)


def test_the_same_seed_gives_the_same_bytes(demo_scene: WallScene) -> None:
    camera = CameraSpec()
    poses = [(400.0, 1150.0), (400.3, 1150.2), (400.6, 1150.4)]
    first = encode_png(render_capture(demo_scene, camera, poses, seed=42)[0])
    again = encode_png(render_capture(demo_scene, camera, poses, seed=42)[0])
    other = encode_png(render_capture(demo_scene, camera, poses, seed=43)[0])
    assert first == again and first != other


def test_a_scene_rebuilt_from_the_file_renders_the_same(
    plant: Plant, demo_scene: WallScene
) -> None:
    rebuilt = WallScene.load(plant, MISSIONS / "wall_defects.json")
    camera = CameraSpec()
    a = render_capture(demo_scene, camera, [(1000.0, 700.0)], seed=1)[0]
    b = render_capture(rebuilt, camera, [(1000.0, 700.0)], seed=1)[0]
    assert np.array_equal(a, b)


def test_png_round_trip_and_content_addressed_storage(
    tmp_path: Path, demo_scene: WallScene
) -> None:
    image, _ = render_capture(demo_scene, CameraSpec(), [(200.0, 1300.0)], seed=7)
    png = encode_png(image)
    name = store_png(tmp_path, png)
    assert len(name) == 64 and set(name) <= set("0123456789abcdef")
    path = tmp_path / "captures" / name[:2] / f"{name}.png"
    assert path.is_file() and capture_path(tmp_path, name) == path
    assert store_png(tmp_path, png) == name  # the same picture is one file
    assert [p.name for p in path.parent.iterdir()] == [f"{name}.png"]  # no temporary left
    loaded = load_png(tmp_path, name)
    assert loaded == png
    back = decode_png(loaded)
    assert back.dtype == np.uint8 and back.shape == (960, 1280) and np.array_equal(back, image)


@pytest.mark.parametrize(
    "name",
    [
        "../../etc/passwd",
        "../" + "a" * 61,
        "a" * 63,
        "a" * 65,
        "A" * 64,
        "a" * 64 + ".png",
        "/" + "a" * 63,
        "a" * 62 + "/.",
        "",
        "g" * 64,
        "a" * 63 + "\n",
    ],
)
def test_storage_refuses_names_that_are_not_a_sha(tmp_path: Path, name: str) -> None:
    with pytest.raises(InputError, match="is not a capture name: 64 lower-case hex digits"):
        load_png(tmp_path, name)
    with pytest.raises(InputError, match="is not a capture name"):
        capture_path(tmp_path, name)


def test_a_missing_or_damaged_capture_is_said_in_words(tmp_path: Path) -> None:
    name = store_png(tmp_path, encode_png(np.zeros((4, 4), dtype=np.uint8)))
    path = capture_path(tmp_path, name)
    path.write_bytes(path.read_bytes()[:-1] + b"\x00")
    with pytest.raises(CaptureCorruptError, match="damaged: its bytes no longer match its name"):
        load_png(tmp_path, name)
    os.unlink(path)
    with pytest.raises(CaptureMissingError, match="is not in the data folder"):
        load_png(tmp_path, name)


def test_only_png_bytes_are_stored(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="is not a PNG image"):
        store_png(tmp_path, b"GIF89a...")
    with pytest.raises(InputError, match="must be uint8"):
        encode_png(np.zeros((4, 4), dtype=np.float32))  # type: ignore[arg-type]


@pytest.mark.parametrize("shape", [(1, 1), (3, 5), (17, 2), (4, 6, 3), (1, 9, 3)])
def test_the_png_encoder_round_trips_through_pillow(shape: tuple[int, ...]) -> None:
    image = np.random.default_rng(len(shape)).integers(0, 256, shape, dtype=np.uint8)
    assert np.array_equal(decode_png(encode_png(image)), image)
    with pytest.raises(InputError, match="must"):
        encode_png(np.zeros((0, 4), dtype=np.uint8))
    with pytest.raises(InputError, match="must be uint8"):
        encode_png(np.zeros((2, 2, 4), dtype=np.uint8))


def test_the_defects_file_is_not_a_mission_and_its_name_is_reserved(tmp_path: Path) -> None:
    import shutil

    from app.missions.store import MissionNameError, MissionStore, validate_mission_name

    shutil.copy(MISSIONS / "wall_defects.json", tmp_path / "wall_defects.json")
    shutil.copy(MISSIONS / "paper_example.json", tmp_path / "paper_example.json")
    names = [entry.name for entry in MissionStore(tmp_path).list()]
    assert names == ["paper_example"]  # not listed as a broken mission
    with pytest.raises(MissionNameError, match="reserved for the wall's ground-truth defects file"):
        validate_mission_name("wall_defects")
