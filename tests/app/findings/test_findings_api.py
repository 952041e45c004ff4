"""Findings over REST: first write, If-Match changes, the audit, the report, who did it."""

from __future__ import annotations

from typing import Any

from fastapi.testclient import TestClient

from .conftest import OPERATOR, OTHER, VIEWER, finished_run

PITTING = {"kind": "pitting", "severity": "monitor", "note": "pits on the crown"}


def _url(run: dict[str, Any], waypoint: int = 1) -> str:
    return f"/api/v1/runs/{run['run_id']}/defects/{waypoint}/finding"


def test_a_finding_is_written_changed_with_its_etag_and_audited(
    client: TestClient, run: dict[str, Any]
) -> None:
    r = client.put(_url(run), json=PITTING, headers={**OPERATOR, "If-None-Match": "*"})
    assert r.status_code == 201, r.json()
    first = r.json()
    assert r.headers["ETag"] == f'"{first["etag"]}"'
    assert first["created_by"] == first["updated_by"] == "j.doe"
    assert first["work_order"] == "WO-4711" and first["label"] == "tube 14"
    assert first["wall"] == "rear" and isinstance(first["tube"], int)

    got = client.get(_url(run), headers=VIEWER)
    assert (
        got.status_code == 200 and got.json() == first and got.headers["ETag"] == r.headers["ETag"]
    )

    worse = {"kind": "pitting", "severity": "repair_now", "measured_size_mm": 3.5}
    r = client.put(_url(run), json=worse, headers={**OTHER, "If-Match": r.headers["ETag"]})
    assert r.status_code == 200, r.json()
    second = r.json()
    assert second["severity"] == "repair_now" and second["etag"] != first["etag"]
    assert second["created_by"] == "j.doe" and second["updated_by"] == "operator (token 3)"

    history = client.get(_url(run) + "/history", headers=VIEWER).json()["changes"]
    assert [c["who"] for c in history] == ["j.doe", "operator (token 3)"]
    assert history[0]["old"] is None and history[0]["new"]["kind"] == "pitting"
    assert history[1]["old"] == {
        "kind": "pitting", "severity": "monitor", "note": "pits on the crown",
        "measured_size_mm": None,
    }  # fmt: skip
    assert history[1]["new"]["measured_size_mm"] == 3.5

    report = client.get(f"/api/v1/runs/{run['run_id']}/report", headers=VIEWER).json()
    assert report["started_by"] == "j.doe" and report["work_order"] == "WO-4711"
    by_waypoint = {d["waypoint"]: d for d in report["defects"]}
    assert by_waypoint[1]["finding"]["etag"] == second["etag"]
    assert by_waypoint[2]["finding"] is None
    assert {"wall", "tube", "across_mm", "elevation_mm"} <= set(by_waypoint[2])


def test_the_previous_outage_finding_at_the_same_place_is_in_the_next_report(
    client: TestClient, run: dict[str, Any]
) -> None:
    assert client.put(_url(run), json=PITTING, headers=OPERATOR).status_code == 201
    later = finished_run(client)
    report = client.get(f"/api/v1/runs/{later['run_id']}/report", headers=VIEWER).json()
    previous = report["defects"][0]["previous_finding"]
    assert previous is not None and previous["run_id"] == run["run_id"]
    assert previous["kind"] == "pitting"
    assert report["defects"][1]["previous_finding"] is None


def test_a_run_carries_the_dispatch_request_work_order_over_the_missions(
    client: TestClient,
) -> None:
    run = finished_run(client, work_order="SAP 4000123 / op 0010")
    report = client.get(f"/api/v1/runs/{run['run_id']}/report", headers=VIEWER).json()
    assert report["work_order"] == "SAP 4000123 / op 0010"
    r = client.put(_url(run, 2), json=PITTING, headers=OPERATOR)
    assert r.json()["work_order"] == "SAP 4000123 / op 0010"
    page = client.get("/api/v1/findings", params={"work_order": "SAP 4000123 / op 0010"},
                      headers=VIEWER).json()  # fmt: skip
    assert [f["waypoint"] for f in page["findings"]] == [2]


def test_every_recorded_write_stores_the_name_never_the_token(
    client: TestClient, run: dict[str, Any]
) -> None:
    client.put(_url(run), json=PITTING, headers=OPERATOR)
    client.post("/api/v1/estop", headers=VIEWER)
    mission = {"name": "kept", "waypoints": [{"x_mm": 1000, "y_mm": 1000}],
               "profile": {"kind": "trapezoid", "v_max_mm_s": 100, "a_max_mm_s2": 100}}  # fmt: skip
    assert client.post("/api/v1/missions", json=mission, headers=OTHER).status_code == 201
    listed = client.get("/api/v1/actions", headers=VIEWER).json()["actions"]
    actions = {(a["who"], a["action"]) for a in listed}
    assert ("j.doe", "run.dispatch") in actions and ("j.doe", "drive.enable") in actions
    assert ("viewer (token 2)", "estop") in actions
    assert ("operator (token 3)", "mission.create") in actions
    data_dir = client.app.state.services.settings.data_dir  # type: ignore[attr-defined]
    for path in data_dir.rglob("*.sqlite3*"):
        raw = path.read_bytes()
        for token in (b"op-token", b"op2-token", b"view-token"):
            assert token not in raw, f"{token!r} in {path.name}"
