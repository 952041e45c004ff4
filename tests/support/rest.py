"""The REST steps most API tests take, on a ``TestClient`` of the app: ready the drive,
plan a mission, wait for a run to end. Tokens are those of ``tests.support.settings``."""

from __future__ import annotations

import time
from typing import Any

from fastapi.testclient import TestClient

from tests.support.settings import OPERATOR_TOKEN, VIEWER_TOKEN

OPERATOR = {"Authorization": f"Bearer {OPERATOR_TOKEN}"}
VIEWER = {"Authorization": f"Bearer {VIEWER_TOKEN}"}
ACTIVE = ("queued", "running", "paused")


def ready_drive(client: TestClient, headers: dict[str, str] = OPERATOR) -> None:
    """Enable and home the drive (each must answer 200)."""
    for action in ("enable", "home"):
        r = client.post(f"/api/v1/drive/{action}", headers=headers)
        assert r.status_code == 200, r.json()


def plan_of(
    client: TestClient, mission: dict[str, Any], headers: dict[str, str] = OPERATOR
) -> dict[str, Any]:
    """POST /plans with an inline mission (must answer 201); the plan."""
    r = client.post("/api/v1/plans", json={"mission": mission}, headers=headers)
    assert r.status_code == 201, r.json()
    body: dict[str, Any] = r.json()
    return body


def plan_id_of(client: TestClient, mission: dict[str, Any]) -> str:
    return str(plan_of(client, mission)["plan_id"])


def wait_end(
    client: TestClient, run_id: str, timeout_s: float = 30.0, *, at_rest: bool = False
) -> dict[str, Any]:
    """Poll the run until it is no longer active (``at_rest``: and no longer stopping);
    the run. AssertionError after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        run: dict[str, Any] = client.get(f"/api/v1/runs/{run_id}", headers=VIEWER).json()
        if run["state"] not in ACTIVE and not (at_rest and run["stopping"]):
            return run
        time.sleep(0.02)
    raise AssertionError(f"run {run_id} did not end")
