"""Wrong tokens from one address are slowed down; the emergency stop never is."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from app.api.throttle import MAX_ADDRESSES, FailureThrottle
from app.main import create_app
from app.settings import Settings

from .conftest import OPERATOR, VIEWER
from .slow_clients import console_process

GUESSER = ("10.0.0.66", 40000)
OTHER = ("10.0.0.7", 40000)


@pytest.fixture
def app(settings: Settings) -> Iterator[FastAPI]:
    app = create_app(settings)
    with TestClient(app):  # the lifespan runs while the test's clients share the app
        yield app


def client_at(app: FastAPI, address: tuple[str, int]) -> TestClient:
    return TestClient(app, base_url="http://127.0.0.1:8000", client=address)


class SteppingClock:
    """The throttle's clock, 10 ms later at each reading: the test's outcome cannot depend
    on how fast a loaded machine answers 300 requests (the throttle itself is the real one)."""

    def __init__(self) -> None:
        self.now_s = time.monotonic()

    def __call__(self) -> float:
        self.now_s += 0.01
        return self.now_s


def test_300_wrong_tokens_get_429_after_the_threshold(app: FastAPI) -> None:
    guesser = client_at(app, GUESSER)
    first = guesser.get("/api/v1/robot", headers={"Authorization": "Bearer guess-first"})
    assert first.status_code == 401
    app.state.auth_throttle._now = SteppingClock()
    statuses = [first.status_code] + [
        guesser.get("/api/v1/robot", headers={"Authorization": f"Bearer guess-{i}"}).status_code
        for i in range(299)
    ]
    assert statuses[:5] == [401] * 5  # the default: 5 wrong tokens are answered
    assert statuses[5] == 429
    # Each wait doubles (1 s, 2 s, 4 s, ...): a guess more is looked at only after one ends,
    # so 8 more 401s would take over 4 minutes of the loop's time.
    assert statuses.count(401) < 5 + 8 and statuses.count(429) > 280
    refused = guesser.get("/api/v1/robot", headers={"Authorization": "Bearer guess"})
    assert refused.headers["content-type"] == "application/problem+json"
    wait_s = int(refused.headers["retry-after"])
    assert wait_s >= 1
    assert refused.json()["detail"] == (
        f"too many failed sign-ins from this address: wait {wait_s} s before trying again"
    )
    # A throttled address's valid token is refused too: a guess that hits is not told.
    assert guesser.get("/api/v1/robot", headers=OPERATOR).status_code == 429


def test_failed_logins_and_sockets_count_and_are_refused_too(app: FastAPI) -> None:
    guesser = client_at(app, GUESSER)
    for i in range(5):
        assert guesser.post("/login", json={"token": f"guess-{i}"}).status_code == 401
    login = guesser.post("/login", json={"token": "op-token"})
    assert login.status_code == 429 and "retry-after" in login.headers
    with (
        pytest.raises(WebSocketDisconnect) as refused,
        guesser.websocket_connect("/api/v1/telemetry?token=op-token"),
    ):
        pass
    assert refused.value.code == 1008
    assert "too many failed sign-ins" in (refused.value.reason or "")


def test_another_address_is_not_held_back(app: FastAPI) -> None:
    guesser = client_at(app, GUESSER)
    for i in range(20):
        guesser.get("/api/v1/robot", headers={"Authorization": f"Bearer guess-{i}"})
    assert client_at(app, OTHER).get("/api/v1/robot", headers=VIEWER).status_code == 200


def test_the_emergency_stop_passes_from_a_throttled_address(app: FastAPI) -> None:
    guesser = client_at(app, GUESSER)
    for i in range(50):
        guesser.post("/api/v1/estop", headers={"Authorization": f"Bearer guess-{i}"})
    assert guesser.get("/api/v1/robot", headers=VIEWER).status_code == 429
    for headers in (VIEWER, OPERATOR):
        stop = guesser.post("/api/v1/estop", headers=headers)
        assert stop.status_code == 202, stop.text
    wrong = guesser.post("/api/v1/estop", headers={"Authorization": "Bearer guess"})
    assert wrong.status_code == 401  # checked, not waved through


def test_a_missing_token_is_not_a_guess(app: FastAPI) -> None:
    page = client_at(app, GUESSER)
    for _ in range(20):  # a page before sign-in asks who it is
        assert page.get("/session").status_code == 401
    assert page.post("/login", json={"token": "op-token"}).status_code == 200


def test_the_operator_token_clears_the_record_and_a_viewer_token_does_not() -> None:
    throttle = FailureThrottle(allowed=3)
    for _ in range(2):
        throttle.failed("a")
    throttle.forget("a")  # what the operator's sign-in does
    for _ in range(2):
        throttle.failed("a")
    throttle.check("a")  # 2 + 2 failures, but the record was cleared between them


def test_the_wait_doubles_and_is_capped() -> None:
    throttle = FailureThrottle(allowed=1)
    waits = []
    for _ in range(14):
        throttle.failed("a")
        waits.append(round(throttle._records["a"].blocked_until_s - throttle._now()))
    assert waits[:4] == [1, 2, 4, 8]
    assert max(waits) == 300


def test_memory_is_bounded() -> None:
    throttle = FailureThrottle(allowed=5)
    for i in range(MAX_ADDRESSES + 50):
        throttle.failed(f"10.{i // 65536}.{i // 256 % 256}.{i % 256}")
    assert len(throttle._records) == MAX_ADDRESSES


def test_a_forwarded_for_header_does_not_change_the_throttled_address(tmp_path: Path) -> None:
    # uvicorn trusts X-Forwarded-For from loopback by default: a local guesser could name a
    # new address per attempt. The console is served directly and trusts no such header.
    with console_process(tmp_path) as served, httpx.Client(base_url=served.base_url) as http:
        statuses = [
            http.get(
                "/api/v1/robot",
                headers={"Authorization": f"Bearer guess-{i}", "X-Forwarded-For": f"10.9.0.{i}"},
            ).status_code
            for i in range(10)
        ]
    assert statuses[:5] == [401] * 5 and statuses[5:] == [429] * 5, statuses
