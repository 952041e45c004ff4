"""An idempotent retry says that it is one; a key reused for another request has its own
problem title."""

from __future__ import annotations

from fastapi.testclient import TestClient

from .conftest import OPERATOR
from .test_runs_api import _plan, _ready, _wait_end


def test_a_replayed_dispatch_says_so_and_a_reused_key_has_its_own_title(
    client: TestClient,
) -> None:
    _ready(client)
    plan_id = _plan(client)
    headers = {**OPERATOR, "Idempotency-Key": "mes-order-4712"}
    first = client.post("/api/v1/runs", json={"plan_id": plan_id}, headers=headers)
    again = client.post("/api/v1/runs", json={"plan_id": plan_id}, headers=headers)
    assert "idempotent-replayed" not in first.headers
    assert again.headers["idempotent-replayed"] == "true"
    assert again.json()["run_id"] == first.json()["run_id"]
    _wait_end(client, first.json()["run_id"])
    other = client.post(
        "/api/v1/runs", json={"plan_id": plan_id, "move_to_start": False}, headers=headers
    )
    problem = other.json()
    assert other.status_code == 422
    assert problem["title"] == "Idempotency-Key reused for a different request"
    assert problem["field"] == "Idempotency-Key" and "needs a new key" in problem["detail"]
