"""POST /plans answers with the settle prediction per stop; GET /plans/{id}/fastest-to-sharp
names the fastest combination of profile kind and shaping to the last sharp picture."""

from __future__ import annotations

from typing import Any

from fastapi.testclient import TestClient

from .conftest import OPERATOR, VIEWER

TWO_STOPS: dict[str, Any] = {
    "name": "two stops",
    "waypoints": [
        {"x_mm": 1000, "y_mm": 900},
        {"x_mm": 700, "y_mm": 800, "dwell_s": 1.0, "label": "crack"},
        {"x_mm": 1300, "y_mm": 1000, "dwell_s": 1.0, "label": "bulge"},
    ],
    "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 400},
}


def test_the_plan_answer_predicts_settle_per_stop_and_names_the_fastest_combination(
    client: TestClient,
) -> None:
    r = client.post("/api/v1/plans", json={"mission": TWO_STOPS}, headers=OPERATOR)
    assert r.status_code == 201, r.json()
    summary = r.json()["summary"]
    stops = summary["settle"]["stops"]
    assert [s["label"] for s in stops] == ["crack", "bulge"]
    assert all(s["settle_s"] >= 0 and s["lowest_mode_hz"] > 5 for s in stops)
    assert "fastest_to_sharp" not in summary  # ten times the plan's work: asked for apart
    plan_id = r.json()["plan_id"]
    answer = client.get(f"/api/v1/plans/{plan_id}/fastest-to-sharp", headers=VIEWER)
    assert answer.status_code == 200, answer.json()
    fastest = answer.json()
    assert fastest["compared"] is True
    options = fastest["options"]
    kinds = {(o["kind"], o["shaping"]) for o in options}
    assert ("trapezoid", None) in kinds and ("trapezoid", "zv") in kinds
    feasible = [o["time_to_last_sharp_s"] for o in options if not o["refused"]]
    assert fastest["time_to_last_sharp_s"] == min(feasible)
    own = next(o for o in options if (o["kind"], o["shaping"]) == ("trapezoid", None))
    assert fastest["this_plan_s"] == own["time_to_last_sharp_s"]
    # Asked again, the same answer (kept per plan, not planned again).
    again = client.get(f"/api/v1/plans/{plan_id}/fastest-to-sharp", headers=VIEWER).json()
    assert again == fastest
    unknown = client.get("/api/v1/plans/nosuchplan/fastest-to-sharp", headers=VIEWER)
    assert unknown.status_code == 404 and "no plan with id 'nosuchplan'" in unknown.text


def test_a_long_mission_is_not_compared_and_says_why(client: TestClient) -> None:
    many = [{"x_mm": 600 + 60 * k, "y_mm": 800 + 20 * (k % 2)} for k in range(14)]
    mission = {**TWO_STOPS, "name": "fourteen", "waypoints": many}
    r = client.post("/api/v1/plans", json={"mission": mission}, headers=OPERATOR)
    assert r.status_code == 201, r.json()
    plan_id = r.json()["plan_id"]
    fastest = client.get(f"/api/v1/plans/{plan_id}/fastest-to-sharp", headers=VIEWER).json()
    assert fastest["compared"] is False
    assert "14 waypoints" in fastest["why"] and "--settle" in fastest["why"]


def test_shaping_bad_input_is_refused_naming_the_field(client: TestClient) -> None:
    unknown = {**TWO_STOPS, "profile": {**TWO_STOPS["profile"], "shaping": "zvdd"}}
    r = client.post("/api/v1/plans", json={"mission": unknown}, headers=OPERATOR)
    assert r.status_code == 422
    assert "shaping" in r.text
    # The top edge: singular statics, no sway mode to tune a shaper to.
    top = {
        **TWO_STOPS,
        "waypoints": [{"x_mm": 1000, "y_mm": 1000}, {"x_mm": 1000, "y_mm": 1500}],
        "profile": {**TWO_STOPS["profile"], "shaping": "zv"},
    }
    r = client.post("/api/v1/plans", json={"mission": top}, headers=OPERATOR)
    assert r.status_code == 422, r.json()
    assert "no vibration mode to tune a shaper to" in r.text and "profile.shaping" in r.text
