"""Missions over REST: CRUD, versions with If-Match, names that cannot escape the folder."""

from __future__ import annotations

import json
import shutil

import pytest
from fastapi.testclient import TestClient

from app.settings import Settings

from .conftest import OPERATOR, ROOT, VIEWER

PAPER = json.loads((ROOT / "missions" / "paper_example.json").read_text())


def _mission(name: str = "wall_a", x: float = 500.0) -> dict[str, object]:
    return {
        "name": name,
        "waypoints": [{"x_mm": x, "y_mm": 800}, {"x_mm": 900, "y_mm": 800, "dwell_s": 1}],
        "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 400},
    }


def test_list_shows_the_stored_missions(client: TestClient) -> None:
    body = client.get("/api/v1/missions", headers=VIEWER).json()
    assert [m["name"] for m in body["missions"]] == ["paper_example"]  # robot.json is not one


def test_create_read_replace_delete(client: TestClient, settings) -> None:
    created = client.post("/api/v1/missions", json=_mission(), headers=OPERATOR)
    assert created.status_code == 201
    assert created.headers["Location"] == "/api/v1/missions/wall_a"
    version = created.json()["version"]
    assert created.headers["ETag"] == f'"{version}"'
    assert (settings.missions_dir / "wall_a.json").exists()

    got = client.get("/api/v1/missions/wall_a", headers=VIEWER)
    assert got.json()["mission"]["waypoints"][1]["dwell_s"] == 1

    changed = client.put(
        "/api/v1/missions/wall_a", json=_mission(x=600), headers={**OPERATOR, "If-Match": version}
    )
    assert changed.status_code == 200 and changed.json()["version"] != version
    assert changed.json()["mission"]["waypoints"][0]["x_mm"] == 600

    gone = client.delete(
        "/api/v1/missions/wall_a", headers={**OPERATOR, "If-Match": changed.json()["version"]}
    )
    assert gone.status_code == 204
    assert client.get("/api/v1/missions/wall_a", headers=VIEWER).status_code == 404


def test_second_create_conflicts(client: TestClient) -> None:
    assert client.post("/api/v1/missions", json=_mission(), headers=OPERATOR).status_code == 201
    again = client.post("/api/v1/missions", json=_mission(), headers=OPERATOR)
    assert again.status_code == 409
    assert "exists already" in again.json()["detail"]


def test_if_match_stops_a_lost_update(client: TestClient, settings) -> None:
    version = client.post("/api/v1/missions", json=_mission(), headers=OPERATOR).json()["version"]
    first = client.put(
        "/api/v1/missions/wall_a", json=_mission(x=600), headers={**OPERATOR, "If-Match": version}
    )
    assert first.status_code == 200
    stale = client.put(
        "/api/v1/missions/wall_a", json=_mission(x=700), headers={**OPERATOR, "If-Match": version}
    )
    assert stale.status_code == 412
    assert stale.headers["content-type"] == "application/problem+json"
    assert "changed since version" in stale.json()["detail"]
    missing = client.put("/api/v1/missions/wall_a", json=_mission(x=700), headers=OPERATOR)
    assert missing.status_code == 428
    # The first client's change survived both.
    stored = json.loads((settings.missions_dir / "wall_a.json").read_text())
    assert stored["waypoints"][0]["x_mm"] == 600


def test_put_with_a_different_name_in_the_body_is_refused(client: TestClient) -> None:
    version = client.post("/api/v1/missions", json=_mission(), headers=OPERATOR).json()["version"]
    r = client.put(
        "/api/v1/missions/wall_a", json=_mission("other"), headers={**OPERATOR, "If-Match": version}
    )
    assert r.status_code == 409 and "differs from the path" in r.json()["detail"]


@pytest.mark.parametrize(
    "name",
    ["..", "..%2F..%2Fetc%2Fpasswd", "a..b", ".hidden", "robot", "x" * 65, "caf\u00e9", "a b"],
)
def test_names_that_could_escape_or_confuse_are_refused(client: TestClient, settings, name) -> None:
    before = sorted(p.name for p in settings.missions_dir.iterdir())
    r = client.get(f"/api/v1/missions/{name}", headers=VIEWER)
    assert r.status_code in (404, 422)
    created = client.post("/api/v1/missions", json=_mission(name), headers=OPERATOR)
    assert created.status_code == 422
    assert created.json()["status"] == 422
    assert sorted(p.name for p in settings.missions_dir.iterdir()) == before


def test_invalid_file_in_the_folder_is_listed_with_its_reason(client: TestClient, settings) -> None:
    (settings.missions_dir / "broken.json").write_text('{"name": "broken", "waypoints": [')
    listing = client.get("/api/v1/missions", headers=VIEWER).json()["missions"]
    broken = next(m for m in listing if m["name"] == "broken")
    assert broken["mission"] is None and "Invalid JSON" in broken["error"]


def test_bad_mission_body_names_the_field_and_stores_nothing(client: TestClient, settings) -> None:
    bad = _mission()
    bad["waypoints"][0]["x_mm"] = "500"  # type: ignore[index]
    r = client.post("/api/v1/missions", json=bad, headers=OPERATOR)
    assert r.status_code == 422
    assert r.json()["errors"][0]["field"] == "waypoints.0.x_mm"
    assert not (settings.missions_dir / "wall_a.json").exists()


def test_temporaries_of_a_killed_save_are_swept_at_start(tmp_path) -> None:
    from app.missions import MissionStore

    (tmp_path / "wall_a.json").write_text(json.dumps(_mission()))
    (tmp_path / ".wall_a.json.k3j9x.tmp").write_text('{"name": "wall_a", "waypo')
    store = MissionStore(tmp_path)
    assert store.swept == [".wall_a.json.k3j9x.tmp"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["wall_a.json"]
    assert store.get("wall_a").mission is not None


def test_the_plant_file_is_not_a_mission_and_its_name_is_reserved(
    client: TestClient, settings: Settings
) -> None:
    shutil.copy(ROOT / "missions" / "plant.json", settings.missions_dir / "plant.json")
    names = [m["name"] for m in client.get("/api/v1/missions", headers=VIEWER).json()["missions"]]
    assert "plant" not in names and "paper_example" in names
    before = (settings.missions_dir / "plant.json").read_bytes()
    r = client.post(
        "/api/v1/missions",
        json={
            "name": "plant",
            "waypoints": [{"x_mm": 400, "y_mm": 900}],
            "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 400},
        },
        headers=OPERATOR,
    )
    assert r.status_code == 422 and "reserved for the plant file" in r.json()["detail"]
    assert (settings.missions_dir / "plant.json").read_bytes() == before
