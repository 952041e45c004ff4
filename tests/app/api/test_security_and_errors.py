"""Tokens and roles, problem+json for every kind of bad request, body limits."""

from __future__ import annotations

import os
import stat

from fastapi.testclient import TestClient

from app.main import create_app

from .conftest import OPERATOR, VIEWER

MUTATING = [
    ("post", "/api/v1/missions"),
    ("put", "/api/v1/missions/paper_example"),
    ("delete", "/api/v1/missions/paper_example"),
    ("post", "/api/v1/plans"),
]


def test_health_needs_no_token(client: TestClient) -> None:
    assert client.get("/api/v1/health").json()["status"] == "ok"


def test_reads_need_a_token(client: TestClient) -> None:
    for path in ("/api/v1/robot", "/api/v1/missions", "/api/v1/missions/paper_example"):
        assert client.get(path).status_code == 401
        assert client.get(path, headers={"Authorization": "Bearer wrong"}).status_code == 401
        assert client.get(path, headers=VIEWER).status_code == 200


def test_writes_need_the_operator_role(client: TestClient) -> None:
    for method, path in MUTATING:
        none = client.request(method, path, json={})
        assert none.status_code == 401, (method, path)
        viewer = client.request(method, path, json={}, headers=VIEWER)
        assert viewer.status_code == 403, (method, path)
        assert "needs the operator role" in viewer.json()["detail"]


def test_generated_token_is_owner_only_and_works(tmp_path, settings) -> None:
    quiet = settings.model_copy(update={"api_tokens": {}, "data_dir": tmp_path / "fresh"})
    with TestClient(create_app(quiet)) as c:
        token_file = tmp_path / "fresh" / "api_token"
        mode = stat.S_IMODE(os.stat(token_file).st_mode)
        assert mode == 0o600
        token = token_file.read_text().strip()
        assert (
            c.get("/api/v1/robot", headers={"Authorization": f"Bearer {token}"}).status_code == 200
        )
    with TestClient(create_app(quiet)) as c:  # a restart keeps the same token
        assert (
            c.get("/api/v1/robot", headers={"Authorization": f"Bearer {token}"}).status_code == 200
        )


def test_robot_in_use(client: TestClient) -> None:
    robot = client.get("/api/v1/robot", headers=VIEWER).json()
    assert robot["frame_width_mm"] == 2000 and robot["tension_min_n"] == 5


def test_bodies_over_the_limit_get_413(client: TestClient) -> None:
    r = client.post(
        "/api/v1/plans",
        content=b"{" + b" " * 2_100_000 + b"}",
        headers={**OPERATOR, "Content-Type": "application/json"},
    )
    assert r.status_code == 413 and "limited to" in r.json()["detail"]


def test_malformed_bodies_get_4xx_problems_never_500(client: TestClient) -> None:
    json_headers = {**OPERATOR, "Content-Type": "application/json"}
    cases = [
        b"[" * 50_000 + b"]" * 50_000,  # deep JSON
        b'{"mission": ',  # truncated
        b'{"mission": {"name": "x", "waypoints": [{"x_mm": Infinity, "y_mm": 1}]}}',
        "\u00e9\u00e8".encode("latin-1"),  # not UTF-8
    ]
    for body in cases:
        r = client.post("/api/v1/plans", content=body, headers=json_headers)
        assert 400 <= r.status_code < 500, (body[:40], r.status_code)
        assert r.headers["content-type"] == "application/problem+json"
    wrong_type = client.post(
        "/api/v1/plans", content=b"mission=1", headers={**OPERATOR, "Content-Type": "text/plain"}
    )
    assert 400 <= wrong_type.status_code < 500


def test_unknown_route_is_a_problem(client: TestClient) -> None:
    r = client.get("/api/v1/nothing", headers=VIEWER)
    assert r.status_code == 404 and r.headers["content-type"] == "application/problem+json"
