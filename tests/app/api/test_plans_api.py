"""Plans over REST: content-hash ids, summaries, violations in words, samples as JSON and CSV."""

from __future__ import annotations

import csv
import io
import json

import pytest
from fastapi.testclient import TestClient

from .conftest import OPERATOR, ROOT, VIEWER

PAPER = json.loads((ROOT / "missions" / "paper_example.json").read_text())


def test_plan_by_name_and_inline_give_the_same_id(client: TestClient) -> None:
    by_name = client.post("/api/v1/plans", json={"mission_name": "paper_example"}, headers=OPERATOR)
    inline = client.post("/api/v1/plans", json={"mission": PAPER}, headers=OPERATOR)
    assert by_name.status_code == inline.status_code == 201
    assert by_name.json()["plan_id"] == inline.json()["plan_id"]
    body = by_name.json()
    assert abs(body["duration_s"] - 38.658) < 1e-9
    assert len(body["segments"]) == 5 and body["warnings"] == []
    assert body["summary"]["lowest_tension_margin_n"] > 0
    assert client.get(f"/api/v1/plans/{body['plan_id']}", headers=VIEWER).json() == body


def test_infeasible_mission_gets_422_with_every_violation(client: TestClient) -> None:
    mission = {**PAPER, "profile": {"kind": "equal_thirds", "v_max_mm_s": 200, "a_max_mm_s2": 100}}
    r = client.post("/api/v1/plans", json={"mission": mission}, headers=OPERATOR)
    assert r.status_code == 422
    assert r.headers["content-type"] == "application/problem+json"
    violations = r.json()["violations"]
    # 2 v^2 / D exceeds 100 mm/s^2 on the 750 mm and 600 mm segments only (800 mm gives 100).
    assert {v["segment"] for v in violations if v["quantity"] == "profile_accel"} == {2, 4}
    assert all(v["message"].startswith("segment ") for v in violations)


def test_plan_request_needs_exactly_one_source(client: TestClient) -> None:
    both = client.post(
        "/api/v1/plans", json={"mission": PAPER, "mission_name": "paper_example"}, headers=OPERATOR
    )
    neither = client.post("/api/v1/plans", json={}, headers=OPERATOR)
    for r in (both, neither):
        assert r.status_code == 422 and "exactly one" in r.json()["detail"]
    missing = client.post("/api/v1/plans", json={"mission_name": "nope"}, headers=OPERATOR)
    assert missing.status_code == 404


def test_unknown_plan_is_404_in_words(client: TestClient) -> None:
    r = client.get("/api/v1/plans/0123456789abcdef", headers=VIEWER)
    assert r.status_code == 404 and "POST /api/v1/plans" in r.json()["detail"]


def test_samples_decimate_and_come_as_csv(client: TestClient) -> None:
    plan_id = client.post("/api/v1/plans", json={"mission": PAPER}, headers=OPERATOR).json()[
        "plan_id"
    ]
    js = client.get(f"/api/v1/plans/{plan_id}/samples?rate_hz=10", headers=VIEWER).json()
    assert js["rate_hz"] == 10 and js["n_samples"] == 388  # every 100th of 38,659, plus the last
    assert js["data"]["t_s"][-1] == 38.658
    text = client.get(
        f"/api/v1/plans/{plan_id}/samples?rate_hz=10", headers={**VIEWER, "Accept": "text/csv"}
    )
    assert text.headers["content-type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(text.text)))
    assert len(rows) == 388 and float(rows[0]["x_mm"]) == 200.0
    too_fast = client.get(f"/api/v1/plans/{plan_id}/samples?rate_hz=5000", headers=VIEWER)
    assert too_fast.status_code == 422 and "control rate" in too_fast.json()["detail"]


def test_a_reserved_name_to_plan_is_refused_in_words(client: TestClient) -> None:
    """'robot' matches the name pattern but names the robot file: 422, not a server error."""
    for name in ("robot", "Robot"):
        r = client.post("/api/v1/plans", json={"mission_name": name}, headers=OPERATOR)
        assert r.status_code == 422, r.text
        assert r.json()["title"] == "Invalid request"
        assert "reserved for the robot file" in r.json()["detail"]
        assert r.json()["errors"][0]["field"] == "mission_name"


@pytest.mark.parametrize("name", ["robot", "PLANT", "a..b", "-dash", "a/b"])
def test_a_bad_mission_name_gets_the_same_422_on_missions_and_plans(
    client: TestClient, name: str
) -> None:
    """One refusal of one name, whichever route and layer (the model's pattern or the store's
    reserved names) finds it: the same title and reason, under each request's own field."""
    mission = {**PAPER, "name": name}
    stored = client.post("/api/v1/missions", json=mission, headers=OPERATOR)
    planned = client.post("/api/v1/plans", json={"mission_name": name}, headers=OPERATOR)
    assert stored.status_code == planned.status_code == 422, (stored.text, planned.text)
    assert stored.json()["title"] == planned.json()["title"] == "Invalid request"
    [stored_error] = stored.json()["errors"]
    [planned_error] = planned.json()["errors"]
    assert (stored_error["field"], planned_error["field"]) == ("name", "mission_name")
    assert stored_error["reason"] == planned_error["reason"]
    assert (
        "reserved" in stored_error["reason"]
        or "mission names are 1 to 64" in (stored_error["reason"])
    )


def test_a_mission_in_metres_is_warned_about_in_the_refusal(client: TestClient) -> None:
    mission = {
        "name": "in_metres",
        "waypoints": [{"x_mm": 0.4, "y_mm": 0.9}, {"x_mm": 1.3, "y_mm": 1.05}],
        "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 400},
    }
    r = client.post("/api/v1/plans", json={"mission": mission}, headers=OPERATOR)
    assert r.status_code == 422
    problem = r.json()
    assert "did you mean millimetres?" in problem["detail"]
    assert any("under 10 mm" in w for w in problem["warnings"])
