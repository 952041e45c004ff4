"""An emergency stop stays latched until acknowledged with POST /drive/reset: one enable
must not re-arm the drive (machinery practice: the reset is a separate, deliberate act)."""

from __future__ import annotations

import time

from fastapi.testclient import TestClient

from .conftest import OPERATOR, VIEWER
from .test_runs_api import _plan, _ready


def _drive(client: TestClient) -> dict[str, object]:
    drive: dict[str, object] = client.get("/api/v1/drive", headers=VIEWER).json()
    return drive


def test_enable_and_dispatch_are_refused_until_the_stop_is_acknowledged(
    client: TestClient,
) -> None:
    _ready(client)
    plan_id = _plan(client)
    assert _drive(client)["estop_latched_at"] is None
    stop = client.post("/api/v1/estop", headers=VIEWER)
    assert stop.status_code == 202 and stop.json()["drive"]["estop_latched_at"]
    deadline = time.monotonic() + 10
    while _drive(client)["state"] == "quick_stop_active":
        assert time.monotonic() < deadline
        time.sleep(0.02)
    enable = client.post("/api/v1/drive/enable", headers=OPERATOR)
    assert enable.status_code == 409
    assert "still latched" in enable.json()["detail"] and "/drive/reset" in enable.json()["detail"]
    dispatch = client.post("/api/v1/runs", json={"plan_id": plan_id}, headers=OPERATOR)
    assert dispatch.status_code == 409 and "still latched" in dispatch.json()["detail"]
    assert _drive(client)["state"] == "switch_on_disabled"  # nothing re-armed it

    acknowledged = client.post("/api/v1/drive/reset", headers=OPERATOR)
    assert acknowledged.status_code == 200 and acknowledged.json()["estop_latched_at"] is None
    # The platform never lost its position (the stop kept tracking it), so no new homing.
    assert client.post("/api/v1/drive/enable", headers=OPERATOR).json()["homed"] is True
    run = client.post("/api/v1/runs", json={"plan_id": plan_id}, headers=OPERATOR)
    assert run.status_code == 202


def test_a_reset_with_nothing_latched_and_no_fault_still_says_there_is_nothing_to_reset(
    client: TestClient,
) -> None:
    reset = client.post("/api/v1/drive/reset", headers=OPERATOR)
    assert reset.status_code == 409 and "nothing to reset" in reset.json()["detail"]
