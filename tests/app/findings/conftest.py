"""An app with named tokens, and finished runs of a two-defect mission to find things on."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import Settings

ROOT = Path(__file__).resolve().parents[3]
OPERATOR = {"Authorization": "Bearer op-token"}  # named j.doe
OTHER = {"Authorization": "Bearer op2-token"}  # a plain role: 'operator (token 3)'
VIEWER = {"Authorization": "Bearer view-token"}
TWO_DEFECTS: dict[str, Any] = {
    "name": "wall_b_row_3",
    "work_order": "WO-4711",
    "waypoints": [
        {"x_mm": 1000, "y_mm": 1000},
        {"x_mm": 1400, "y_mm": 900, "dwell_s": 0.3, "label": "tube 14"},
        {"x_mm": 900, "y_mm": 700, "dwell_s": 0.3, "label": "tube 7"},
    ],
    "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 400},
}


@pytest.fixture
def settings_overrides() -> dict[str, Any]:
    """Named tokens (every recorded write stores the name), plans in the request's thread."""
    return {
        "api_tokens": {
            "op-token": {"role": "operator", "name": "j.doe"},
            "view-token": "viewer",
            "op2-token": "operator",
        },
        "plan_workers": 0,
    }


@pytest.fixture
def client(settings: Settings) -> Iterator[TestClient]:
    with TestClient(create_app(settings)) as test_client:
        yield test_client


def ready(client: TestClient) -> None:
    for action in ("enable", "home"):
        r = client.post(f"/api/v1/drive/{action}", headers=OPERATOR)
        assert r.status_code == 200, r.json()


def plan(client: TestClient, mission: dict[str, Any] = TWO_DEFECTS) -> str:
    r = client.post("/api/v1/plans", json={"mission": mission}, headers=OPERATOR)
    assert r.status_code == 201, r.json()
    return str(r.json()["plan_id"])


def wait_end(client: TestClient, run_id: str, timeout_s: float = 60.0) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        run: dict[str, Any] = client.get(f"/api/v1/runs/{run_id}", headers=VIEWER).json()
        if run["state"] not in ("queued", "running", "paused") and not run["stopping"]:
            return run
        time.sleep(0.02)
    raise AssertionError(f"run {run_id} did not end")


def finished_run(
    client: TestClient, mission: dict[str, Any] = TWO_DEFECTS, **body: Any
) -> dict[str, Any]:
    """Dispatch ``mission`` as j.doe and follow it to its end."""
    ready(client)
    r = client.post("/api/v1/runs", json={"plan_id": plan(client, mission), **body},
                    headers=OPERATOR)  # fmt: skip
    assert r.status_code == 202, r.json()
    run = wait_end(client, r.json()["run_id"])
    assert run["state"] == "completed", run
    return run


@pytest.fixture
def run(client: TestClient) -> dict[str, Any]:
    return finished_run(client)
