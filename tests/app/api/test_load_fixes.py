"""What the load test changed (docs/load.md): the mission list re-reads only changed files,
telemetry frames are taken once for every subscriber, the dependencies stay correct."""

from __future__ import annotations

import json
import os
from pathlib import Path

from fastapi.testclient import TestClient

from app.main import create_app
from app.missions import MissionStore
from app.settings import Settings
from cdpr_core import Mission

from .conftest import OPERATOR, VIEWER


def _mission(name: str, dwell_s: float) -> Mission:
    return Mission.model_validate(
        {
            "name": name,
            "waypoints": [
                {"x_mm": 400, "y_mm": 900, "dwell_s": dwell_s},
                {"x_mm": 1300, "y_mm": 1050},
            ],
            "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 400},
        }
    )


def test_the_mission_list_parses_a_file_again_only_when_it_changed(tmp_path: Path) -> None:
    store = MissionStore(tmp_path)
    store.create(_mission("a", 1.0))
    store.create(_mission("b", 1.0))
    first = store.list()
    assert [e.name for e in first] == ["a", "b"]
    assert all(x is y for x, y in zip(first, store.list(), strict=True))  # nothing re-read

    saved = store.replace("a", _mission("a", 2.0), first[0].version)
    second = store.list()
    assert second[0] == saved and second[0].version != first[0].version
    assert second[0].mission is not None and second[0].mission.waypoints[0].dwell_s == 2.0
    assert second[1] is first[1]

    path = tmp_path / "b.json"  # edited by hand, in place (same inode), to the same size
    text = path.read_text().replace('"dwell_s": 1.0', '"dwell_s": 3.0')
    assert len(text) == path.stat().st_size
    path.write_text(text)
    os.utime(path, ns=(path.stat().st_atime_ns, path.stat().st_mtime_ns + 1_000_000))
    third = store.list()
    assert third[1].mission is not None and third[1].mission.waypoints[0].dwell_s == 3.0

    path.write_text("{not json")
    assert store.list()[1].mission is None and store.list()[1].error
    store.delete("a", store.get("a").version)
    assert [e.name for e in store.list()] == ["b"]


def test_the_mission_list_over_rest_follows_saves(client: TestClient) -> None:
    before = client.get("/api/v1/missions", headers=VIEWER).json()["missions"]
    created = client.post(
        "/api/v1/missions", headers=OPERATOR, json=json.loads(_mission("m", 1.0).to_json())
    )
    assert created.status_code == 201
    body = json.loads(_mission("m", 2.0).to_json())
    put = client.put(
        "/api/v1/missions/m", headers={**OPERATOR, "If-Match": created.headers["ETag"]}, json=body
    )
    assert put.status_code == 200
    listed = {
        m["name"]: m for m in client.get("/api/v1/missions", headers=VIEWER).json()["missions"]
    }
    assert len(listed) == len(before) + 1
    assert listed["m"]["version"] == put.json()["version"] != created.json()["version"]


def test_every_subscriber_gets_whole_frames_with_its_own_send_time(client: TestClient) -> None:
    with (
        client.websocket_connect("/api/v1/telemetry", headers=VIEWER) as one,
        client.websocket_connect("/api/v1/telemetry?token=view-token") as two,
    ):
        frames = [json.loads(ws.receive_text()) for ws in (one, two, one, two)]
    for frame in frames:
        assert {"at", "drive", "run_id", "cadence", "sent_at_s"} <= set(frame)
        assert frame["drive"]["state"] and isinstance(frame["sent_at_s"], float)
    assert frames[2]["sent_at_s"] > frames[0]["sent_at_s"]


def test_the_async_dependencies_still_check_roles(client: TestClient) -> None:
    assert client.get("/api/v1/drive").status_code == 401
    assert client.get("/api/v1/drive", headers={"Authorization": "Bearer nope"}).status_code == 401
    assert client.get("/api/v1/drive", headers=VIEWER).status_code == 200
    assert client.post("/api/v1/drive/enable", headers=VIEWER).status_code == 403
    assert client.post("/api/v1/drive/enable", headers=OPERATOR).status_code == 200


def test_blocking_handlers_get_the_configured_number_of_threads(settings: Settings) -> None:
    from anyio import to_thread

    def tokens() -> float:
        return to_thread.current_default_thread_limiter().total_tokens

    with TestClient(create_app(settings.model_copy(update={"request_threads": 3}))) as client:
        assert client.portal is not None
        assert client.portal.call(tokens) == 3  # the loop the requests run on
        assert client.get("/api/v1/drive", headers=VIEWER).status_code == 200


def test_a_plan_by_name_still_plans_and_is_kept(client: TestClient) -> None:
    first = client.post("/api/v1/plans", json={"mission_name": "paper_example"}, headers=OPERATOR)
    assert first.status_code == 201, first.text
    again = client.post("/api/v1/plans", json={"mission_name": "paper_example"}, headers=OPERATOR)
    assert again.json()["plan_id"] == first.json()["plan_id"]
    assert again.headers["Location"] == f"/api/v1/plans/{first.json()['plan_id']}"
    missing = client.post("/api/v1/plans", json={"mission_name": "nope"}, headers=OPERATOR)
    assert missing.status_code == 404 and "nope" in missing.json()["detail"]
