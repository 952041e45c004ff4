"""POST /plans with "order": the fastest visiting order against the given one, and its 422s."""

from __future__ import annotations

from typing import Any

from fastapi.testclient import TestClient

from cdpr_core.routing import MAX_FASTEST_DEFECTS

from .conftest import OPERATOR, VIEWER

# Back and forth across the wall: the given order crosses it four times.
CROSSING: dict[str, Any] = {
    "name": "crossing",
    "waypoints": [
        {"x_mm": 300, "y_mm": 800, "label": "start"},
        {"x_mm": 1700, "y_mm": 900, "dwell_s": 0.5, "label": "right low"},
        {"x_mm": 400, "y_mm": 1000, "dwell_s": 1.0, "label": "left mid"},
        {"x_mm": 1600, "y_mm": 1100, "dwell_s": 0.25, "label": "right high"},
        {"x_mm": 500, "y_mm": 700, "dwell_s": 0.75, "label": "left low"},
    ],
    "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 300},
}


def _post(client: TestClient, **body: Any) -> Any:
    return client.post("/api/v1/plans", json={"mission": CROSSING, **body}, headers=OPERATOR)


def test_fastest_order_saves_time_and_keeps_labels_dwells_and_the_start(
    client: TestClient,
) -> None:
    given = _post(client)
    assert given.status_code == 201, given.json()
    assert given.json()["order"] == [0, 1, 2, 3, 4] and given.json()["time_saved_s"] == 0.0
    fastest = _post(client, order="fastest")
    assert fastest.status_code == 201, fastest.json()
    out = fastest.json()
    order = out["order"]
    assert order[0] == 0 and sorted(order) == [0, 1, 2, 3, 4] and order != [0, 1, 2, 3, 4]
    assert out["time_saved_s"] > 0
    assert abs(given.json()["duration_s"] - out["duration_s"] - out["time_saved_s"]) < 1e-6
    assert out["route"]["method"] == "exact" and out["plan_id"] != given.json()["plan_id"]
    # The plan held under that id is the reordered mission: each waypoint as given.
    plan = client.app.state.services.plans.get(out["plan_id"])  # type: ignore[attr-defined]
    planned = [(w.label, w.dwell_s, w.x_mm, w.y_mm) for w in plan.mission.waypoints]
    sent = CROSSING["waypoints"]
    assert planned == [
        (sent[i]["label"], sent[i].get("dwell_s", 0.0), sent[i]["x_mm"], sent[i]["y_mm"])
        for i in order
    ]
    # The same request again: the route is remembered, the same plan comes back.
    again = _post(client, order="fastest").json()
    assert again["plan_id"] == out["plan_id"] and again["order"] == order
    # ... and the given order is still planned as given (order is part of the key).
    assert _post(client).json()["plan_id"] == given.json()["plan_id"]
    assert client.get("/api/v1/plans/progress", headers=VIEWER).json() == {"jobs": []}


def test_closed_fastest_route_returns_to_the_start(client: TestClient) -> None:
    r = _post(client, order="fastest", closed=True)
    assert r.status_code == 201, r.json()
    order = r.json()["order"]
    assert order[0] == 0 and order[-1] == 0 and sorted(order[:-1]) == [0, 1, 2, 3, 4]
    assert r.json()["route"]["closed"] is True


def test_unknown_order_closed_without_fastest_and_too_many_defects_are_422(
    client: TestClient,
) -> None:
    r = _post(client, order="shortest")
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "order"
    r = _post(client, closed=True)
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "closed"
    r = _post(client, order="fastest", closed="yes")
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "closed"
    n = MAX_FASTEST_DEFECTS + 1
    many = {
        **CROSSING,
        "waypoints": [
            {"x_mm": 400 + (k % 20) * 60, "y_mm": 500 + (k // 20) * 60} for k in range(n + 1)
        ],
    }
    r = client.post("/api/v1/plans", json={"mission": many, "order": "fastest"}, headers=OPERATOR)
    assert r.status_code == 422, r.json()
    assert r.json()["errors"][0]["field"] == "waypoints"
    assert f"at most {MAX_FASTEST_DEFECTS} defects" in r.json()["detail"]
