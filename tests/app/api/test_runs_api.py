"""Runs and the drive over REST: dispatch, follow to the report, idempotency, refusals,
pause/resume/abort, emergency stop, fault injection, telemetry frames. Simulated clock."""

from __future__ import annotations

import time
from typing import Any

import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from app.runs import Dispatcher
from tests.app.runs.conftest import tick_until
from tests.support.rest import plan_id_of, ready_drive, wait_end

from .conftest import OPERATOR, VIEWER

SHORT = {
    "name": "short",
    "waypoints": [
        {"x_mm": 1000, "y_mm": 1000},
        {"x_mm": 1400, "y_mm": 900, "dwell_s": 0.5, "label": "tube 14"},
        {"x_mm": 900, "y_mm": 700, "dwell_s": 0.5, "label": "tube 7"},
    ],
    "profile": {"kind": "trapezoid", "v_max_mm_s": 150, "a_max_mm_s2": 300},
}


_ready, _wait_end = ready_drive, wait_end


def _plan(client: TestClient, mission: dict[str, Any] = SHORT) -> str:
    return plan_id_of(client, mission)


def test_mission_is_dispatched_and_followed_to_its_report(client: TestClient) -> None:
    _ready(client)
    plan_id = _plan(client)
    r = client.post("/api/v1/runs", json={"plan_id": plan_id}, headers=OPERATOR)
    assert r.status_code == 202 and r.json()["state"] in ("queued", "running")
    assert r.headers["Location"] == f"/api/v1/runs/{r.json()['run_id']}"
    run = _wait_end(client, r.json()["run_id"])
    assert run["state"] == "completed" and run["progress"] == 1.0

    report = client.get(f"/api/v1/runs/{run['run_id']}/report", headers=VIEWER).json()
    labels = [d["label"] for d in report["defects"]]
    assert labels == ["tube 14", "tube 7"]
    for defect in report["defects"]:
        assert defect["error_mm"] < 1.0  # reached within a millimetre of the target
        assert defect["reached_mm"] is not None and defect["captured_at"] is not None

    events = client.get(f"/api/v1/runs/{run['run_id']}/events", headers=VIEWER).json()["events"]
    assert [e for e in events if e["kind"] == "capture"]
    listing = client.get("/api/v1/runs", headers=VIEWER).json()
    assert listing["runs"][0]["run_id"] == run["run_id"]
    samples = client.get(f"/api/v1/runs/{run['run_id']}/telemetry", headers=VIEWER).json()
    assert len(samples["samples"]) > 10


def test_retried_dispatch_with_the_same_key_starts_one_run(client: TestClient) -> None:
    _ready(client)
    plan_id = _plan(client)
    headers = {**OPERATOR, "Idempotency-Key": "mes-order-4711"}
    first = client.post("/api/v1/runs", json={"plan_id": plan_id}, headers=headers)
    again = client.post("/api/v1/runs", json={"plan_id": plan_id}, headers=headers)
    assert first.status_code == again.status_code == 202
    assert first.json()["run_id"] == again.json()["run_id"]
    _wait_end(client, first.json()["run_id"])
    assert len(client.get("/api/v1/runs", headers=VIEWER).json()["runs"]) == 1
    other = client.post(
        "/api/v1/runs", json={"plan_id": plan_id, "move_to_start": False}, headers=headers
    )
    assert other.status_code == 422 and "different request" in other.json()["detail"]


@pytest.fixture
def stepped(client: TestClient) -> Dispatcher:
    """The console's dispatcher with its loop stopped: the test ticks it (in lockstep with
    the requests), so a run moves only when the test says and never races them."""
    dispatcher: Dispatcher = client.app.state.services.dispatcher  # type: ignore[attr-defined]
    dispatcher.stop()
    return dispatcher


def _state(client: TestClient, run_id: str) -> str:
    return str(client.get(f"/api/v1/runs/{run_id}", headers=VIEWER).json()["state"])


def test_second_dispatch_while_a_run_is_active_is_refused(
    client: TestClient, stepped: Dispatcher
) -> None:
    _ready(client)
    plan_id = _plan(client)
    first = client.post("/api/v1/runs", json={"plan_id": plan_id}, headers=OPERATOR).json()
    second = client.post("/api/v1/runs", json={"plan_id": plan_id}, headers=OPERATOR)
    assert _state(client, first["run_id"]) == "queued"  # no tick yet: it cannot have ended
    assert second.status_code == 409 and "one run at a time" in second.json()["detail"]
    tick_until(stepped, lambda: _state(client, first["run_id"]) == "running")
    third = client.post("/api/v1/runs", json={"plan_id": plan_id}, headers=OPERATOR)
    assert third.status_code == 409 and "one run at a time" in third.json()["detail"]
    tick_until(stepped, lambda: _state(client, first["run_id"]) == "completed", 5000)


def test_dispatch_refuses_a_drive_that_is_not_ready(client: TestClient) -> None:
    plan_id = _plan(client)
    r = client.post("/api/v1/runs", json={"plan_id": plan_id}, headers=OPERATOR)
    assert r.status_code == 409
    assert "enable" in r.json()["detail"]


def test_no_approach_refuses_with_the_distance(client: TestClient) -> None:
    _ready(client)
    away = {**SHORT, "waypoints": [{"x_mm": 600, "y_mm": 800}, {"x_mm": 900, "y_mm": 800}]}
    r = client.post(
        "/api/v1/runs", json={"plan_id": _plan(client, away), "move_to_start": False},
        headers=OPERATOR,
    )  # fmt: skip
    assert r.status_code == 409
    assert "447.2 mm from the mission start" in r.json()["detail"]  # home is (1000, 1000)


def test_unknown_plan_and_run_are_404(client: TestClient) -> None:
    _ready(client)
    assert (
        client.post("/api/v1/runs", json={"plan_id": "f" * 32}, headers=OPERATOR).status_code == 404
    )
    assert client.get("/api/v1/runs/nope", headers=VIEWER).status_code == 404


def test_pause_resume_and_abort(client: TestClient, stepped: Dispatcher) -> None:
    _ready(client)
    long_mission = {**SHORT, "waypoints": SHORT["waypoints"] * 3, "name": "long"}
    run_id = client.post(
        "/api/v1/runs", json={"plan_id": _plan(client, long_mission)}, headers=OPERATOR
    ).json()["run_id"]
    tick_until(stepped, lambda: _state(client, run_id) == "running")
    paused = client.post(f"/api/v1/runs/{run_id}/pause", headers=OPERATOR)
    assert paused.status_code == 200, paused.text  # the run moves only when ticked
    assert paused.json()["state"] == "paused"
    for _ in range(20):  # held: ticks do not move it on
        stepped.tick()
    assert _state(client, run_id) == "paused"
    resumed = client.post(f"/api/v1/runs/{run_id}/resume", headers=OPERATOR)
    assert resumed.status_code == 200 and resumed.json()["state"] == "running"
    aborted = client.post(f"/api/v1/runs/{run_id}/abort", headers=OPERATOR)
    assert aborted.status_code == 200
    tick_until(stepped, lambda: _state(client, run_id) not in ("running", "paused"))
    run = client.get(f"/api/v1/runs/{run_id}", headers=VIEWER).json()
    assert run["state"] == "aborted"
    again = client.post(f"/api/v1/runs/{run_id}/pause", headers=OPERATOR)
    assert again.status_code == 409


def test_emergency_stop_is_accepted_from_a_viewer_in_every_state(client: TestClient) -> None:
    assert client.post("/api/v1/estop", headers=VIEWER).status_code == 202  # nothing running
    assert client.post("/api/v1/drive/reset", headers=OPERATOR).status_code == 200  # acknowledge
    _ready(client)
    run_id = client.post("/api/v1/runs", json={"plan_id": _plan(client)}, headers=OPERATOR).json()[
        "run_id"
    ]
    r = client.post("/api/v1/estop", headers=VIEWER)
    assert r.status_code == 202 and r.json()["accepted"] is True
    run = _wait_end(client, run_id)
    assert run["state"] in ("aborted", "completed")
    deadline = time.monotonic() + 10
    while client.get("/api/v1/drive", headers=VIEWER).json()["state"] == "operation_enabled":
        assert time.monotonic() < deadline, "the drive was not disabled after the stop"
        time.sleep(0.02)
    assert client.post("/api/v1/estop").status_code == 401


def test_injected_fault_ends_the_run_faulted_and_reset_recovers(client: TestClient) -> None:
    _ready(client)
    run_id = client.post("/api/v1/runs", json={"plan_id": _plan(client)}, headers=OPERATOR).json()[
        "run_id"
    ]
    r = client.post("/api/v1/drive/sim/faults", json={"kind": "slack_cable"}, headers=OPERATOR)
    assert r.status_code == 200
    run = _wait_end(client, run_id)
    assert run["state"] == "faulted" and run["reason"]
    # The run ends faulted when the fault is found; the drive may still be braking in its
    # fault reaction (CiA 402 "fault reaction active") for a moment before it reports fault.
    deadline = time.monotonic() + 10
    while (drive := client.get("/api/v1/drive", headers=VIEWER).json())["state"] != "fault":
        assert drive["state"] == "fault_reaction_active", drive
        assert time.monotonic() < deadline, "the drive never reached its fault state"
        time.sleep(0.01)
    assert drive["fault"]["message"]
    assert client.post("/api/v1/drive/reset", headers=OPERATOR).status_code == 200
    _ready(client)
    next_run = client.post("/api/v1/runs", json={"plan_id": _plan(client)}, headers=OPERATOR)
    assert next_run.status_code == 202
    assert _wait_end(client, next_run.json()["run_id"])["state"] == "completed"


def test_unknown_fault_kind_names_the_field(client: TestClient) -> None:
    r = client.post("/api/v1/drive/sim/faults", json={"kind": "gremlins"}, headers=OPERATOR)
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "kind"


@pytest.mark.parametrize(
    ("method", "path"),
    [
        ("post", "/api/v1/runs"), ("post", "/api/v1/runs/x/pause"),
        ("post", "/api/v1/runs/x/resume"), ("post", "/api/v1/runs/x/abort"),
        ("post", "/api/v1/drive/enable"),
        ("post", "/api/v1/drive/disable"), ("post", "/api/v1/drive/home"),
        ("post", "/api/v1/drive/reset"), ("post", "/api/v1/drive/sim/faults"),
    ],
)  # fmt: skip
def test_moving_the_robot_needs_the_operator_role(client: TestClient, method, path) -> None:
    assert client.request(method, path, json={}).status_code == 401
    assert client.request(method, path, json={}, headers=VIEWER).status_code == 403


def test_telemetry_websocket_delivers_frames(client: TestClient) -> None:
    with client.websocket_connect("/api/v1/telemetry", headers=VIEWER) as ws:
        frames = [ws.receive_json() for _ in range(5)]
    assert all(f["drive"]["state"] == "switch_on_disabled" for f in frames)
    assert {"x_mm", "y_mm", "cable_length_mm", "tension_n"} <= set(frames[0]["drive"])
    gaps = [b["sent_at_s"] - a["sent_at_s"] for a, b in zip(frames, frames[1:], strict=False)]
    assert max(gaps) < 0.2  # frames keep coming (the 25 Hz rate is measured in bench/)


def test_telemetry_websocket_refuses_without_a_token(client: TestClient) -> None:
    with (
        pytest.raises(WebSocketDisconnect) as info,
        client.websocket_connect("/api/v1/telemetry") as ws,
    ):
        ws.receive_json()
    assert info.value.code == 1008
