"""The plant over REST: walls and station, moving the frame (If-Match, never during a run,
kept over a restart, the shipped file untouched), a plan made before a move refused at
dispatch, tube/elevation missions, both coordinate forms in runs and reports, and station
proposals."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import Settings
from cdpr_core import MissionFileError
from tests.support.rest import plan_of, ready_drive, wait_end

from .conftest import OPERATOR, ROOT, VIEWER

SHIPPED = ROOT / "missions" / "plant.json"
HOME = {"wall": "rear", "frame_origin_u_mm": 5000.0, "frame_origin_elevation_mm": 31500.0}
TUBE_MISSION = {
    "name": "rear_tubes",
    "waypoints": [
        {"tube": 75, "elevation_mm": 32_500, "label": "start"},
        {"tube": 80, "elevation_mm": 32_300, "dwell_s": 0.5},
        {"x_mm": 900, "y_mm": 700, "dwell_s": 0.5, "label": "by x/y"},
    ],
    "profile": {"kind": "trapezoid", "v_max_mm_s": 150, "a_max_mm_s2": 300},
}


_ready, _wait_end = ready_drive, wait_end


def _plan(client: TestClient, mission: dict[str, Any] = TUBE_MISSION) -> dict[str, Any]:
    return plan_of(client, mission)


def _move(client: TestClient, station: dict[str, Any], version: str | None) -> Any:
    headers = {**OPERATOR, **({"If-Match": f'"{version}"'} if version else {})}
    return client.put("/api/v1/plant/station", json=station, headers=headers)


def test_get_plant_gives_the_walls_the_station_and_its_etag(client: TestClient) -> None:
    r = client.get("/api/v1/plant", headers=VIEWER)
    assert r.status_code == 200
    body = r.json()
    assert body["station"] == HOME and [w["name"] for w in body["walls"]] == ["rear", "left"]
    assert r.headers["ETag"] == f'"{body["version"]}"'


def test_a_move_is_recorded_kept_over_a_restart_and_never_written_to_the_plant_file(
    settings: Settings,
) -> None:
    shipped = SHIPPED.read_bytes()
    moved = {**HOME, "frame_origin_u_mm": 6000.0}
    with TestClient(create_app(settings)) as client:
        version = client.get("/api/v1/plant", headers=VIEWER).json()["version"]
        r = _move(client, moved, version)
        assert r.status_code == 200, r.json()
        assert r.json()["station"] == moved and r.json()["version"] != version
        actions = client.get("/api/v1/actions", headers=VIEWER).json()["actions"]
        move = next(a for a in actions if a["action"] == "station.move")
        assert move["who"] and move["who"] != OPERATOR["Authorization"].split()[-1]
        assert move["data"]["frame_origin_u_mm"] == 6000.0
    with TestClient(create_app(settings)) as client:  # a restart
        assert client.get("/api/v1/plant", headers=VIEWER).json()["station"] == moved
    recorded = json.loads((settings.data_dir / "plant_station.json").read_text())
    assert recorded["station"] == moved and recorded["station_history"][-1]["at"]
    assert SHIPPED.read_bytes() == shipped


def test_a_move_needs_the_current_version_and_an_operator(client: TestClient) -> None:
    version = client.get("/api/v1/plant", headers=VIEWER).json()["version"]
    moved = {**HOME, "frame_origin_u_mm": 6000.0}
    r = _move(client, moved, None)
    assert r.status_code == 428 and "If-Match" in r.json()["detail"]
    r = client.put(
        "/api/v1/plant/station", json=moved, headers={**VIEWER, "If-Match": f'"{version}"'}
    )
    assert r.status_code == 403
    assert _move(client, moved, version).status_code == 200
    r = _move(client, HOME, version)  # the version before that move: stale
    assert r.status_code == 412 and "the station changed since version" in r.json()["detail"]
    assert client.get("/api/v1/plant", headers=VIEWER).json()["station"] == moved


@pytest.mark.parametrize(
    ("station", "field", "says"),
    [
        (
            {**HOME, "frame_origin_u_mm": 11_000.0},
            "station.frame_origin_u_mm",
            "the 2000 mm wide frame at 11000 mm reaches u = 13000 mm, 1000 mm past the rear "
            "wall's right edge",
        ),
        (
            {**HOME, "frame_origin_elevation_mm": 47_000.0},
            "station.frame_origin_elevation_mm",
            "above the rear wall's top",
        ),
        ({**HOME, "wall": "front"}, "station", "'front' is not a wall of this plant"),
        ({**HOME, "frame_origin_u_mm": -5.0}, "station", "puts P1 off the rear wall"),
    ],
)
def test_a_station_off_the_wall_is_refused_naming_the_field_and_nothing_changes(
    client: TestClient, settings: Settings, station: dict[str, Any], field: str, says: str
) -> None:
    version = client.get("/api/v1/plant", headers=VIEWER).json()["version"]
    r = _move(client, station, version)
    assert r.status_code == 422, r.json()
    body = r.json()
    assert says in body["detail"] and any(e["field"] == field for e in body["errors"]), body
    assert client.get("/api/v1/plant", headers=VIEWER).json()["station"] == HOME
    assert not (settings.data_dir / "plant_station.json").exists()


def test_a_plan_made_before_the_frame_moved_is_refused_at_dispatch(client: TestClient) -> None:
    _ready(client)
    old = _plan(client)
    assert old["summary"]["station"] == HOME
    version = client.get("/api/v1/plant", headers=VIEWER).json()["version"]
    assert _move(client, {**HOME, "frame_origin_u_mm": 5100.0}, version).status_code == 200
    r = client.post("/api/v1/runs", json={"plan_id": old["plan_id"]}, headers=OPERATOR)
    assert r.status_code == 409, r.json()
    detail = r.json()["detail"]
    assert "the frame moved since this plan was made" in detail and "plan again" in detail
    assert "frame_origin_u_mm = 5000" in detail and "frame_origin_u_mm = 5100" in detail
    new = _plan(client)  # planned again: another id, at the new station, dispatched
    assert new["plan_id"] != old["plan_id"]
    assert new["summary"]["station"]["frame_origin_u_mm"] == 5100.0
    r = client.post("/api/v1/runs", json={"plan_id": new["plan_id"]}, headers=OPERATOR)
    assert r.status_code == 202, r.json()
    _wait_end(client, r.json()["run_id"])


def test_the_frame_cannot_move_during_a_run(client: TestClient) -> None:
    _ready(client)
    slow = {**TUBE_MISSION, "waypoints": [{**w, "dwell_s": 5} for w in TUBE_MISSION["waypoints"]]}
    r = client.post(
        "/api/v1/runs", json={"plan_id": _plan(client, slow)["plan_id"]}, headers=OPERATOR
    )
    run_id = r.json()["run_id"]
    version = client.get("/api/v1/plant", headers=VIEWER).json()["version"]
    r = _move(client, {**HOME, "frame_origin_u_mm": 5100.0}, version)
    assert r.status_code == 409 and "cannot be recorded during a run" in r.json()["detail"]
    assert client.get("/api/v1/plant", headers=VIEWER).json()["station"] == HOME
    client.post(f"/api/v1/runs/{run_id}/abort", headers=OPERATOR)
    _wait_end(client, run_id)


def test_a_tube_mission_is_stored_planned_run_and_reported_in_both_forms(
    client: TestClient,
) -> None:
    r = client.post("/api/v1/missions", json=TUBE_MISSION, headers=OPERATOR)
    assert r.status_code == 201, r.json()
    assert r.json()["mission"]["waypoints"][0] == {
        "tube": 75, "elevation_mm": 32_500.0, "dwell_s": 0.0, "label": "start"
    }  # fmt: skip
    _ready(client)
    r = client.post("/api/v1/plans", json={"mission_name": "rear_tubes"}, headers=OPERATOR)
    assert r.status_code == 201, r.json()
    targets = r.json()["summary"]["targets"]
    assert [t["tube"] for t in targets[:2]] == [75, 80] and targets[1]["wall"] == "rear"
    assert targets[0]["x_mm"] == pytest.approx(75 * 76.2 - 76.2 + 56.4 - 5000)
    assert targets[0]["y_mm"] == pytest.approx(1000)
    r = client.post("/api/v1/runs", json={"plan_id": r.json()["plan_id"]}, headers=OPERATOR)
    run_id = r.json()["run_id"]
    assert _wait_end(client, run_id)["state"] == "completed"
    defects = client.get(f"/api/v1/runs/{run_id}/report", headers=VIEWER).json()["defects"]
    assert len(defects) == 2
    first, second = defects
    assert (first["wall"], first["tube"]) == ("rear", 80)
    assert first["elevation_mm"] == pytest.approx(32_300) and first["across_mm"] == pytest.approx(0)
    assert first["x_mm"] == pytest.approx(targets[1]["x_mm"]) and first["y_mm"] == pytest.approx(
        800
    )
    assert (second["x_mm"], second["y_mm"]) == (900.0, 700.0)  # the x/y one gets its tube too
    assert second["tube"] == 78 and second["elevation_mm"] == pytest.approx(32_200)


@pytest.mark.parametrize(
    ("waypoint", "field", "says"),
    [
        ({"tube": 200, "elevation_mm": 32_500}, "waypoints.0.tube", "not on the rear wall"),
        (
            {"tube": 75, "elevation_mm": 32_500, "wall": "front"},
            "waypoints.0.wall",
            "'front' is not a wall",
        ),
        (
            {"tube": 140, "elevation_mm": 32_500},
            "waypoints.0.tube",
            "3.8 m right of this station's reach: a station with frame_origin_u_mm = 8750",
        ),
        (
            {"x_mm": 500, "y_mm": 900, "tube": 75, "elevation_mm": 32_500},
            "waypoints.0.tube",
            "give either x_mm/y_mm or tube + elevation_mm, not both",
        ),
    ],
)
def test_a_bad_tube_waypoint_is_refused_naming_the_field(
    client: TestClient, waypoint: dict[str, Any], field: str, says: str
) -> None:
    mission = {**TUBE_MISSION, "waypoints": [waypoint, {"x_mm": 1000, "y_mm": 900}]}
    r = client.post("/api/v1/plans", json={"mission": mission}, headers=OPERATOR)
    assert r.status_code == 422, r.json()
    body = r.json()
    assert says in body["detail"] and any(e["field"].endswith(field) for e in body["errors"])


def test_a_version_3_mission_is_refused(client: TestClient) -> None:
    r = client.post(
        "/api/v1/missions", json={**TUBE_MISSION, "schema_version": 3}, headers=OPERATOR
    )
    assert r.status_code == 422 and "update the console to open it" in r.json()["detail"]
    assert client.get("/api/v1/missions/rear_tubes", headers=VIEWER).status_code == 404


def test_stations_are_proposed_for_a_defect_list(client: TestClient) -> None:
    defects = [
        {"tube": 75, "elevation_mm": 32_500},
        {"wall": "rear", "tube": 80, "elevation_mm": 32_300},
        {"tube": 140, "elevation_mm": 20_000},
        {"tube": 1, "elevation_mm": 20_000},  # too near the wall's edge for any station
    ]
    r = client.post("/api/v1/plant/stations", json={"defects": defects}, headers=OPERATOR)
    assert r.status_code == 200, r.json()
    body = r.json()
    assert body["count"] == 2 and body["lower_bound"] <= body["count"]
    assert body["unreached"] == [3]
    assert sorted(i for s in body["stations"] for i in s["defects"]) == [0, 1, 2]
    assert body["stations"][0]["current"] is True  # today's station reaches the first two


@pytest.mark.parametrize(
    ("defect", "field"),
    [
        ({"tube": 158, "elevation_mm": 32_500}, "defects.0.tube"),
        ({"wall": "front", "tube": 5, "elevation_mm": 32_500}, "defects.0.wall"),
        ({"tube": 5, "elevation_mm": 60_000}, "defects.0.elevation_mm"),
        ({"tube": 5.5, "elevation_mm": 32_500}, "defects.0.tube"),
    ],
)
def test_a_bad_defect_for_stations_is_refused_naming_the_field(
    client: TestClient, defect: dict[str, Any], field: str
) -> None:
    r = client.post("/api/v1/plant/stations", json={"defects": [defect]}, headers=OPERATOR)
    assert r.status_code == 422, r.json()
    assert any(e["field"].endswith(field) for e in r.json()["errors"]), r.json()


def test_a_bad_plant_file_refuses_the_start_in_words(settings: Settings, tmp_path: Path) -> None:
    bad = json.loads(SHIPPED.read_text())
    bad["walls"][0]["numbering"] = "top_to_bottom"
    path = tmp_path / "plant.json"
    path.write_text(json.dumps(bad))
    broken = settings.model_copy(update={"plant_file": path})
    refused = pytest.raises(MissionFileError, match=r"walls\.0\.numbering: .*left_to_right")
    with refused, TestClient(create_app(broken)):
        pass
