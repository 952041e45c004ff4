"""The login cookie changes nothing unless the request comes from the console's own page.

A page on another port of the same host (same site: SameSite=Strict lets the cookie go)
must not disable the drive, with or without CORS, nor read the telemetry over the cookie.
Bearer clients send no Origin and are unaffected.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from app.main import create_app
from app.settings import Settings

from .conftest import OPERATOR

OWN = "http://127.0.0.1:8000"
FOREIGN = "http://127.0.0.1:9999"  # another port of the same host: the same site


@pytest.fixture
def console(settings: Settings) -> Iterator[TestClient]:
    with TestClient(create_app(settings), base_url=OWN) as client:
        assert client.post("/login", json={"token": "op-token"}).status_code == 200
        assert client.post("/api/v1/drive/enable", headers=OPERATOR).status_code == 200
        yield client


def drive_state(client: TestClient) -> str:
    state: str = client.get("/api/v1/drive", headers=OPERATOR).json()["state"]
    return state


@pytest.mark.parametrize(
    "headers",
    [
        {"Origin": FOREIGN},
        {"Origin": FOREIGN, "Sec-Fetch-Site": "same-site"},
        {"Origin": "null"},  # a sandboxed frame or a file:// page
        {},  # a no-cors request as a tool makes it: the cookie, no Origin
        {"Origin": OWN, "Sec-Fetch-Site": "cross-site"},  # the browser's word wins
    ],
    ids=["foreign", "same-site", "null", "no origin", "cross-site fetch metadata"],
)
def test_a_cookie_post_from_another_origin_does_not_disable_the_drive(
    console: TestClient, headers: dict[str, str]
) -> None:
    assert "cdpr_token" in console.cookies
    refused = console.post("/api/v1/drive/disable", headers=headers)
    assert refused.status_code == 403, refused.text
    assert refused.headers["content-type"] == "application/problem+json"
    assert "must come from the console's own page" in refused.json()["detail"]
    assert "Authorization: Bearer" in refused.json()["detail"]
    assert drive_state(console) == "operation_enabled"


def test_a_cookie_post_from_the_own_page_works(console: TestClient) -> None:
    done = console.post(
        "/api/v1/drive/disable", headers={"Origin": OWN, "Sec-Fetch-Site": "same-origin"}
    )
    assert done.status_code == 200, done.text
    assert drive_state(console) != "operation_enabled"


def test_a_bearer_client_needs_no_origin(console: TestClient) -> None:
    console.cookies.clear()
    done = console.post("/api/v1/drive/disable", headers=OPERATOR)
    assert done.status_code == 200, done.text
    assert drive_state(console) != "operation_enabled"


def test_cookie_reads_need_no_origin(console: TestClient) -> None:
    # A cross-origin page cannot read a response (no CORS), and GETs change nothing.
    assert console.get("/api/v1/drive").status_code == 200


def test_another_page_can_neither_sign_in_nor_out(console: TestClient) -> None:
    assert console.post("/logout", headers={"Origin": FOREIGN}).status_code == 403
    assert console.get("/session").status_code == 200  # still signed in
    login = console.post("/login", json={"token": "view-token"}, headers={"Origin": FOREIGN})
    assert login.status_code == 403
    assert console.get("/session").json() == {"role": "operator"}


@pytest.mark.parametrize("origin", [FOREIGN, None], ids=["foreign origin", "no origin"])
def test_the_telemetry_socket_refuses_the_cookie_from_another_origin(
    console: TestClient, origin: str | None
) -> None:
    # (the test client always sends Host: testserver on a WebSocket)
    headers = {"cookie": "cdpr_token=op-token"}
    if origin is not None:
        headers["origin"] = origin
    with (
        pytest.raises(WebSocketDisconnect) as refused,
        console.websocket_connect("/api/v1/telemetry", headers=headers),
    ):
        pass
    assert refused.value.code == 1008
    assert "console's own page" in (refused.value.reason or "")


def test_the_telemetry_socket_serves_the_cookie_on_the_own_page(console: TestClient) -> None:
    headers = {"cookie": "cdpr_token=op-token", "origin": "http://testserver"}
    with console.websocket_connect("/api/v1/telemetry", headers=headers) as socket_:
        assert "sent_at_s" in socket_.receive_json()
    with console.websocket_connect(
        "/api/v1/telemetry", headers={**OPERATOR, "origin": FOREIGN}
    ) as socket_:  # a bearer header is no ambient credential: a page cannot make one
        assert "sent_at_s" in socket_.receive_json()
