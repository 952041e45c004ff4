"""An app with named tokens, and finished runs of a two-defect mission to find things on."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from tests.support import rest
from tests.support.rest import plan_id_of, ready_drive

ROOT = Path(__file__).resolve().parents[3]
OPERATOR = rest.OPERATOR  # named j.doe here
OTHER = {"Authorization": "Bearer op2-token"}  # a plain role: 'operator (token 3)'
VIEWER = rest.VIEWER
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


ready = ready_drive


def plan(client: TestClient, mission: dict[str, Any] = TWO_DEFECTS) -> str:
    return plan_id_of(client, mission)


def wait_end(client: TestClient, run_id: str, timeout_s: float = 60.0) -> dict[str, Any]:
    """The run ended and at rest (its captures and findings are written by then)."""
    return rest.wait_end(client, run_id, timeout_s, at_rest=True)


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
