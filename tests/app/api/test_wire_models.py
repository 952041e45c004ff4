"""The wire models of answers that services build as dicts (app/api/wire): each lists
every key a real run gives, and a route sends exactly what its service gave."""

from __future__ import annotations

import json
import re
import time
from typing import Any

from fastapi.testclient import TestClient
from pydantic import BaseModel

from app.api.schemas import PlanOut
from app.api.wire.runs import CaptureList, ReportDefect, RunEvents, RunReport, TelemetryPage
from app.api.wire.system import ActionPage
from app.services import Services

from .conftest import OPERATOR

MISSION = {
    "name": "wall_b_row_3",
    "waypoints": [
        {"tube": 72, "elevation_mm": 32400, "dwell_s": 2, "label": "crack"},
        {"tube": 84, "elevation_mm": 32550, "dwell_s": 2, "label": "bulge"},
    ],
    "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 400},
}


def _completed_run(client: TestClient) -> str:
    plan = client.post("/api/v1/plans", json={"mission": MISSION}, headers=OPERATOR)
    assert plan.status_code == 201, plan.text
    for step in ("enable", "home"):
        assert client.post(f"/api/v1/drive/{step}", headers=OPERATOR).status_code == 200
    run = client.post("/api/v1/runs", json={"plan_id": plan.json()["plan_id"]}, headers=OPERATOR)
    assert run.status_code == 202, run.text
    run_id: str = run.json()["run_id"]
    deadline = time.monotonic() + 120
    while client.get(f"/api/v1/runs/{run_id}", headers=OPERATOR).json()["state"] in (
        "queued",
        "running",
    ):
        assert time.monotonic() < deadline, "the run did not end"
        time.sleep(0.2)
    # The camera renders after the dwell: wait until both pictures are done.
    while any(
        c["state"] == "pending"
        for c in client.get(f"/api/v1/runs/{run_id}/captures", headers=OPERATOR).json()["captures"]
    ):
        assert time.monotonic() < deadline, "the captures were not stored"
        time.sleep(0.2)
    return run_id


def _unlisted(model: BaseModel, path: str = "") -> list[str]:
    """Keys of ``model`` and its nested models that their class does not list."""
    found = [f"{path}{key}" for key in model.model_extra or {}]
    for name in type(model).model_fields:
        value = getattr(model, name)
        if isinstance(value, BaseModel):
            found += _unlisted(value, f"{path}{name}.")
        elif isinstance(value, list):
            for i, item in enumerate(value):
                if isinstance(item, BaseModel):
                    found += _unlisted(item, f"{path}{name}[{i}].")
    return found


def _same_json(served: Any, given: Any) -> bool:
    """The same JSON text, key order aside: 2 stays 2, never 2.0, a missing key missing."""
    return json.dumps(served, sort_keys=True) == json.dumps(given, sort_keys=True, default=str)


def test_a_real_runs_answers_are_listed_whole_and_sent_as_given(client: TestClient) -> None:
    run_id = _completed_run(client)
    services: Services = client.app.state.services  # type: ignore[attr-defined]

    report = client.get(f"/api/v1/runs/{run_id}/report", headers=OPERATOR).json()
    model = RunReport.model_validate(report)
    # The capture's pose, footprint and exposure figures pass through unlisted, by design.
    assert [k for k in _unlisted(model) if not re.match(r"defects\[\d\]\.capture\.", k)] == []
    assert [d.status for d in model.defects] == ["captured", "captured"]
    assert isinstance(model.defects[0], ReportDefect) and model.defects[0].capture is not None
    assert _same_json(report, services.findings.report(run_id))

    events = client.get(f"/api/v1/runs/{run_id}/events", headers=OPERATOR).json()
    assert _unlisted(RunEvents.model_validate(events)) == []
    assert _same_json(events["events"], services.dispatcher.events(run_id))

    page = client.get(f"/api/v1/runs/{run_id}/telemetry?limit=50", headers=OPERATOR).json()
    assert _unlisted(TelemetryPage.model_validate(page)) == []
    rows, cursor = services.runs.telemetry_page(run_id, 50, None)
    assert _same_json(page["samples"], rows) and page["next_cursor"] == cursor

    captures = client.get(f"/api/v1/runs/{run_id}/captures", headers=OPERATOR).json()
    assert [c.waypoint for c in CaptureList.model_validate(captures).captures] == [0, 1]
    assert services.captures is not None
    assert _same_json(captures["captures"], services.captures.listing(run_id))

    actions = client.get("/api/v1/actions", headers=OPERATOR).json()
    assert _unlisted(ActionPage.model_validate(actions)) == []
    assert [a["action"] for a in actions["actions"]][:3] == [
        "run.dispatch",
        "drive.home",
        "drive.enable",
    ]

    robot = client.get("/api/v1/robot", headers=OPERATOR).json()
    assert _same_json(robot, services.robot.model_dump())


def test_a_plans_summary_and_route_are_listed_whole_and_sent_as_given(
    client: TestClient,
) -> None:
    services: Services = client.app.state.services  # type: ignore[attr-defined]
    three = {
        **MISSION,
        "waypoints": [
            *MISSION["waypoints"],  # type: ignore[list-item]
            {"tube": 76, "elevation_mm": 32300, "dwell_s": 1, "label": "pit"},
        ],
    }
    for order in ("as_given", "fastest"):
        asked = {"mission": three, "order": order}
        made = client.post("/api/v1/plans", json=asked, headers=OPERATOR)
        assert made.status_code == 201, made.text
        plan_id = made.json()["plan_id"]
        read = client.get(f"/api/v1/plans/{plan_id}", headers=OPERATOR).json()
        for served in (made.json(), read):
            model = PlanOut.model_validate(served)
            assert _unlisted(model) == [], order
            given = services.plans.get(plan_id).summary()
            given.pop("segments")
            assert _same_json(served["summary"], given)
            assert _same_json(served["route"], services.plans.route_of(plan_id))
        assert made.json()["route"]["method"] == ("as_given" if order == "as_given" else "exact")
