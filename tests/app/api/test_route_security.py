"""Every route, walked: who may call it, and the security headers on what it answers.

The walk is driven by the app itself: every operation in its OpenAPI schema, and every
route the schema leaves out, which must be listed in NOT_IN_SCHEMA (so a new route
cannot slip in unclassified). Without a token each refuses with 401, a viewer token
on a write gets 403, except where the design says otherwise, asserted explicitly:
GET /api/v1/health needs no token; POST /api/v1/estop takes any authenticated
client, viewers included (whoever can see the robot may stop it); POST /login and
/logout are how a browser gets and drops its session; the console page, its static
files and the API description are public.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.routing import iter_route_contexts
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from app.api.security_headers import _installed_viser_hashes, page_policy, scene_policy
from app.main import create_app
from app.settings import Settings
from tests.e2e.harness import BROWSER_ARGS, CHROMIUM

from .conftest import OPERATOR, VIEWER, serving

APP = create_app(Settings(api_tokens={"t": "operator"}, enable_scene=False))  # routes only
OPERATIONS = sorted(
    (method.upper(), path)
    for path, operations in APP.openapi()["paths"].items()
    for method in operations
)
WRITES = {"POST", "PUT", "PATCH", "DELETE"}
PUBLIC = {("GET", "/api/v1/health"), ("POST", "/login"), ("POST", "/logout")}
VIEWER_MAY_WRITE = {("POST", "/api/v1/estop")}
# Routes the schema leaves out, and who may use them.
NOT_IN_SCHEMA = {
    ("GET", "/openapi.json"): "anyone",
    ("GET", "/docs"): "anyone",
    ("GET", "/docs/assets/{name}"): "anyone",
    ("GET", "/"): "anyone",  # the sign-in page itself
    ("GET", "/static/{name}"): "anyone",
    ("GET", "/scene/"): "operator",
    ("WEBSOCKET", "/api/v1/telemetry"): "viewer",
    ("WEBSOCKET", "/scene"): "operator",
}
EXAMPLE_PARAMS = {"name": "paper_example", "plan_id": "0" * 32, "run_id": "0" * 32, "waypoint": "1"}
HEADERS = {
    "x-content-type-options": "nosniff",
    "referrer-policy": "no-referrer",
    "x-frame-options": "SAMEORIGIN",
}


def concrete(path: str) -> str:
    if path == "/static/{name}":
        return "/static/console.js"
    if path == "/docs/assets/{name}":
        return "/docs/assets/swagger-ui.css"
    return re.sub(r"\{(\w+)\}", lambda m: EXAMPLE_PARAMS[m.group(1)], path)


def assert_security_headers(response: Any) -> None:
    for name, value in HEADERS.items():
        assert response.headers.get(name) == value, (response.request.url, name)
    policy = response.headers["content-security-policy"]
    assert "frame-ancestors 'self'" in policy and "object-src 'none'" in policy, policy


def test_every_route_is_in_the_schema_or_classified_here() -> None:
    routes = set()
    for route in iter_route_contexts(APP.routes):
        for method in route.methods or {"WEBSOCKET"}:
            if method != "HEAD":
                routes.add((method, route.path))
    assert routes == set(OPERATIONS) | set(NOT_IN_SCHEMA)


@pytest.mark.parametrize(("method", "path"), OPERATIONS)
def test_each_operation_refuses_strangers_and_viewers_on_writes(
    client: TestClient, method: str, path: str
) -> None:
    url = concrete(path)
    body = {} if method in WRITES else None
    none = client.request(method, url, json=body)
    wrong = client.request(method, url, json=body, headers={"Authorization": "Bearer nope"})
    viewer = client.request(method, url, json=body, headers=VIEWER)
    operator = client.request(method, url, json=body, headers=OPERATOR)
    for response in (none, wrong, viewer, operator):
        assert_security_headers(response)
    if (method, path) in PUBLIC:
        assert none.status_code not in (401, 403), none.text
        return
    assert none.status_code == 401, none.text
    assert none.headers["content-type"] == "application/problem+json"
    assert "Authorization: Bearer" in none.json()["detail"]
    assert wrong.status_code == 401 and "not valid" in wrong.json()["detail"]
    if method in WRITES and (method, path) not in VIEWER_MAY_WRITE:
        assert viewer.status_code == 403, viewer.text
        assert "needs the operator role" in viewer.json()["detail"]
    else:
        assert viewer.status_code not in (401, 403), viewer.text
    assert operator.status_code not in (401, 403), operator.text


def test_health_needs_no_token(client: TestClient) -> None:
    response = client.get("/api/v1/health")
    assert response.status_code == 200 and response.json()["status"] == "ok"


def test_a_viewer_may_stop_the_robot(client: TestClient) -> None:
    """By design: whoever can see the robot may stop it."""
    assert client.post("/api/v1/estop").status_code == 401  # but not a stranger
    response = client.post("/api/v1/estop", headers=VIEWER)
    assert response.status_code == 202 and response.json()["accepted"] is True
    assert client.post("/api/v1/drive/enable", headers=VIEWER).status_code == 403


def test_routes_outside_the_schema(client: TestClient) -> None:
    for (method, path), who in NOT_IN_SCHEMA.items():
        if method == "WEBSOCKET":
            continue
        url = concrete(path)
        none = client.request(method, url)
        assert_security_headers(none)
        if who == "anyone":
            assert none.status_code == 200, (path, none.status_code)
            continue
        assert none.status_code == 401, path
        assert client.request(method, url, headers=VIEWER).status_code == 403, path
        # past authentication: the scene is off here, so it says so
        assert client.request(method, url, headers=OPERATOR).status_code == 404, path


@pytest.mark.parametrize(
    "headers",
    [{}, {"Authorization": "Bearer nope"}, {"cookie": "cdpr_token=nope"}],
    ids=["no token", "wrong token", "wrong cookie"],
)
def test_the_telemetry_socket_refuses_without_a_valid_token(
    client: TestClient, headers: dict[str, str]
) -> None:
    with (
        pytest.raises(WebSocketDisconnect) as refused,
        client.websocket_connect("/api/v1/telemetry", headers=headers),
    ):
        pass
    assert refused.value.code == 1008


def test_the_telemetry_socket_serves_a_viewer(client: TestClient) -> None:
    with client.websocket_connect("/api/v1/telemetry", headers=VIEWER) as socket_:
        frame = socket_.receive_json()
    assert "sent_at_s" in frame


def test_the_scene_socket_refuses_without_the_cookie(client: TestClient) -> None:
    with (
        pytest.raises(WebSocketDisconnect) as refused,
        client.websocket_connect("/scene", subprotocols=["viser-v1.1.1"], headers=OPERATOR),
    ):
        pass
    assert refused.value.code == 1008  # a bearer header is not the operator's browser session


def test_headers_on_refusals_made_outside_the_routes(client: TestClient) -> None:
    too_big = client.post(
        "/api/v1/plans",
        content=b"{" + b" " * 2_100_000 + b"}",
        headers={**OPERATOR, "Content-Type": "application/json"},
    )
    assert too_big.status_code == 413
    unknown = client.get("/api/v1/nothing", headers=VIEWER)
    assert unknown.status_code == 404
    wrong_method = client.patch("/api/v1/missions", headers=OPERATOR)
    assert wrong_method.status_code == 405 and wrong_method.headers["allow"] == "GET, POST"
    for response in (too_big, unknown, wrong_method):
        assert_security_headers(response)


def test_an_unexpected_error_has_the_headers_too_and_tells_nothing(settings: Settings) -> None:
    app = create_app(settings)

    @app.get("/api/v1/boom")
    def boom() -> None:
        raise RuntimeError("secret internals at /srv/console/app.py line 12")

    with TestClient(app, raise_server_exceptions=False) as client:
        response = client.get("/api/v1/boom")
    assert response.status_code == 500
    assert_security_headers(response)  # sent by ServerErrorMiddleware, outside the middleware
    assert "internals" not in response.text and "Traceback" not in response.text


def test_the_page_policy_names_no_other_origin(client: TestClient) -> None:
    page = client.get("/", headers={"Host": "console.plant.example:8000"})
    policy = dict(
        d.strip().split(" ", 1) for d in page.headers["content-security-policy"].split(";")
    )
    assert policy["frame-ancestors"] == "'self'"
    assert policy["script-src"] == "'self'" and policy["style-src"] == "'self'"
    assert policy["frame-src"] == "'self'"  # the scene's iframe, from this origin
    own = "ws://console.plant.example:8000 wss://console.plant.example:8000"
    assert policy["connect-src"] == f"'self' {own}"
    assert "*" not in page.headers["content-security-policy"]
    assert not re.search(r"https?://", page.headers["content-security-policy"])
    assert page.headers["x-frame-options"] == "SAMEORIGIN"


def test_a_host_header_cannot_write_into_the_policy() -> None:
    policy = page_policy("evil.example; script-src *")
    assert "evil" not in policy and "script-src 'self';" in policy


def test_the_scene_policy_allows_viser_by_hash_not_inline_scripts() -> None:
    hashes = _installed_viser_hashes()
    assert hashes is not None and len(hashes) == 2  # viser's page is in the form we know
    policy = dict(d.strip().split(" ", 1) for d in scene_policy("h", hashes).split(";"))
    scripts = policy["script-src"].split()
    assert "'unsafe-inline'" not in scripts and "'unsafe-eval'" not in scripts
    assert "'wasm-unsafe-eval'" in scripts and all(f"'{h}'" in scripts for h in hashes)
    assert policy["style-src"] == "'self' 'unsafe-inline'"
    assert policy["worker-src"] == "'self' blob:"
    assert policy["frame-ancestors"] == "'self'"


@pytest.fixture
def served_with_scene(settings: Settings) -> Iterator[str]:
    """The console with its scene under a real uvicorn, in this process, on loopback."""
    with_scene = settings.model_copy(update={"enable_scene": True})
    with serving(create_app(with_scene), log_level="warning") as port:
        yield f"http://127.0.0.1:{port}"


RECORD_VIOLATIONS = """
window.__violations = [];
document.addEventListener("securitypolicyviolation", (e) =>
  window.__violations.push({directive: e.effectiveDirective, blocked: e.blockedURI}));
"""


@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's Chromium (make test installs it)")
def test_the_page_and_its_scene_run_under_their_policies(
    served_with_scene: str, tmp_path: Path
) -> None:
    """In headless Chromium: sign in, let the scene's iframe load viser's client and
    connect; the page breaks no policy, the scene only the one it is meant to: viser's
    Gaussian-splat sorter builds functions from strings (eval), which this console, which
    draws no splats, does not allow."""
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as driver:
        context = driver.chromium.launch_persistent_context(
            str(tmp_path / "profile"),
            executable_path=str(CHROMIUM),
            headless=True,
            args=BROWSER_ARGS,
        )
        try:
            context.add_init_script(RECORD_VIOLATIONS)
            page = context.pages[0] if context.pages else context.new_page()
            page.goto(served_with_scene + "/")
            page.fill("#token", "op-token")
            page.click("#login-form button[type=submit]")
            scene = page.frame_locator("#scene")
            scene.locator("canvas").first.wait_for(timeout=90_000)
            scene.get_by_role("button", name="Plan preview").wait_for(timeout=60_000)
            found = {
                frame.url.split("?")[0]: frame.evaluate("window.__violations")
                for frame in page.frames
            }
        finally:
            context.close()
    assert found[served_with_scene + "/"] == []
    assert found[served_with_scene + "/scene/"] == [{"directive": "script-src", "blocked": "eval"}]
