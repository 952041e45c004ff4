"""The operator page, the login cookie, and the scene behind the console's own port."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import viser
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from app.main import create_app
from app.settings import Settings

PROTOCOL = f"viser-v{viser.__version__}"


@pytest.fixture
def app_client(settings: Settings) -> Iterator[TestClient]:
    with TestClient(create_app(settings), base_url="http://127.0.0.1:8000") as client:
        yield client


def login(client: TestClient, token: str) -> None:
    response = client.post("/login", json={"token": token})
    assert response.status_code == 200, response.text


def test_the_page_is_served_with_a_strict_policy(app_client: TestClient) -> None:
    page = app_client.get("/")
    assert page.status_code == 200
    assert "EMERGENCY STOP" in page.text
    policy = page.headers["content-security-policy"]
    assert "default-src 'self'" in policy and "frame-ancestors" in policy
    assert "http" not in policy  # nothing from another origin
    script = app_client.get("/static/console.js")
    assert script.status_code == 200
    assert script.headers["content-type"].startswith("text/javascript")
    assert app_client.get("/static/console.css").status_code == 200


@pytest.mark.parametrize("path", ["/", "/static/console.js", "/static/findings.css"])
def test_page_files_are_revalidated_with_their_etag(app_client: TestClient, path: str) -> None:
    """Every load asks again (no-cache) and a browser that has the file gets 304, which keeps
    the ETag, the cache rule and the security headers."""
    first = app_client.get(path)
    assert first.status_code == 200
    assert first.headers["cache-control"] == "no-cache"
    etag = first.headers["etag"]
    assert first.headers["x-content-type-options"] == "nosniff"
    again = app_client.get(path, headers={"If-None-Match": etag})
    assert again.status_code == 304 and again.content == b""
    assert again.headers["etag"] == etag and again.headers["cache-control"] == "no-cache"
    assert "default-src 'self'" in again.headers["content-security-policy"]
    changed = app_client.get(path, headers={"If-None-Match": '"an-older-version"'})
    assert changed.status_code == 200 and changed.content == first.content


@pytest.mark.parametrize("name", ["..%2Fapp%2Fmain.py", "missing.js", ".hidden.js", "x.py"])
def test_only_the_static_folder_is_served(app_client: TestClient, name: str) -> None:
    refused = app_client.get(f"/static/{name}")
    assert refused.status_code == 404
    assert refused.headers["content-type"] == "application/problem+json"
    if "%2F" not in name:  # a path with a slash in it matches no route at all
        assert "in the console's static folder" in refused.json()["detail"]


def test_login_sets_an_http_only_strict_cookie(app_client: TestClient) -> None:
    assert app_client.get("/session").status_code == 401
    refused = app_client.post("/login", json={"token": "guess"})
    assert refused.status_code == 401
    assert "not valid" in refused.json()["detail"]
    response = app_client.post("/login", json={"token": "op-token"})
    cookie = response.headers["set-cookie"]
    assert "cdpr_token=op-token" in cookie
    assert "HttpOnly" in cookie and "SameSite=strict" in cookie
    assert "Secure" not in cookie  # plain http is fine on loopback
    assert app_client.get("/session").json() == {"role": "operator"}
    assert app_client.get("/api/v1/missions").status_code == 200  # the cookie works for REST
    app_client.post("/logout")
    assert app_client.get("/session").status_code == 401


def test_off_loopback_the_cookie_is_secure(settings: Settings) -> None:
    with TestClient(create_app(settings), base_url="https://console.plant.example") as client:
        cookie = client.post("/login", json={"token": "view-token"}).headers["set-cookie"]
    assert "Secure" in cookie


def test_the_scene_page_needs_the_operator_role(app_client: TestClient) -> None:
    assert app_client.get("/scene/").status_code == 401
    login(app_client, "view-token")
    assert app_client.get("/scene/").status_code == 403
    assert app_client.get("/scene/state").status_code == 200  # viewers may read the state
    login(app_client, "op-token")
    page = app_client.get("/scene/")
    assert page.status_code == 200
    assert page.headers["x-frame-options"] == "SAMEORIGIN"
    assert "<html" in page.text[:2000].lower()


def test_the_scene_socket_is_proxied_to_viser_with_its_subprotocol(
    app_client: TestClient,
) -> None:
    login(app_client, "op-token")
    # (the test client always sends Host: testserver on a WebSocket)
    headers = {"cookie": "cdpr_token=op-token", "origin": "http://testserver"}
    with app_client.websocket_connect("/scene", subprotocols=[PROTOCOL], headers=headers) as ws:
        assert ws.accepted_subprotocol == PROTOCOL
        first = ws.receive_bytes()  # viser replays the scene as soon as a client connects
        assert len(first) > 0


@pytest.mark.parametrize(
    ("headers", "subprotocols"),
    [
        ({}, [PROTOCOL]),  # no cookie
        ({"cookie": "cdpr_token=view-token"}, [PROTOCOL]),  # a viewer
        ({"cookie": "cdpr_token=op-token"}, []),  # not a viser client
        ({"cookie": "cdpr_token=op-token", "origin": "http://evil.example"}, [PROTOCOL]),
    ],
)
def test_the_scene_socket_refuses_strangers(
    app_client: TestClient, headers: dict[str, str], subprotocols: list[str]
) -> None:
    with (
        pytest.raises(WebSocketDisconnect) as refused,
        app_client.websocket_connect("/scene", subprotocols=subprotocols, headers=headers),
    ):
        pass
    assert refused.value.code == 1008


def test_without_the_scene_its_routes_say_so(settings: Settings) -> None:
    off = settings.model_copy(update={"enable_scene": False})
    with TestClient(create_app(off), base_url="http://127.0.0.1:8000") as client:
        login(client, "op-token")
        response = client.get("/scene/")
        assert response.status_code == 404
        assert "not running" in response.json()["detail"]
