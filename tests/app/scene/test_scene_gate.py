"""viser's port admits only the console's proxy: a local process or a page in the operator's
browser that opens ``ws://127.0.0.1:<viser port>`` itself cannot see the scene or press its
buttons (issue 19). The console runs for real (create_app, a real drive on the simulated
clock); the attacker is a plain ``websockets`` client sending the click viser's own client
would send."""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator
from typing import Any

import msgspec
import pytest
import viser
from fastapi.testclient import TestClient
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from app.main import create_app
from app.scene import gate
from app.settings import Settings

PROTOCOL = f"viser-v{viser.__version__}"
WAIT_S = 20.0


@pytest.fixture
def app_client(settings: Settings) -> Iterator[TestClient]:
    with TestClient(create_app(settings), base_url="http://127.0.0.1:8000") as client:
        yield client


def services_of(client: TestClient) -> Any:
    return client.app.state.services  # type: ignore[attr-defined]


# viser counts a client once it reports its camera; only then does it act on its clicks.
CAMERA = msgspec.msgpack.encode(
    {
        "type": "ViewerCameraMessage",
        "wxyz": (1.0, 0.0, 0.0, 0.0),
        "position": (1.0, 1.0, 3.0),
        "fov": 1.0,
        "near": 0.01,
        "far": 100.0,
        "image_height": 600,
        "image_width": 800,
        "look_at": (1.0, 1.0, 0.0),
        "up_direction": (0.0, 1.0, 0.0),
    }
)


def enable_click(scene: Any) -> list[bytes]:
    """The frames viser's client sends when the operator presses the panel's Enable."""
    uuid = scene.panel.drive_buttons._impl.uuid
    click = {"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": "Enable"}}
    return [CAMERA, msgspec.msgpack.encode(click)]


def drive_state(client: TestClient) -> str:
    state: str = services_of(client).drive.telemetry().state
    return state


def try_direct(port: int, frames: list[bytes], headers: dict[str, str] | None = None) -> int:
    """Open viser's port as a stranger would and send ``frames``; the HTTP status it got."""
    try:
        with connect(
            f"ws://127.0.0.1:{port}",
            subprotocols=[PROTOCOL],  # type: ignore[list-item]
            additional_headers=headers,
            open_timeout=10,
            proxy=None,
        ) as socket_:
            socket_.recv(timeout=10)  # it got the scene
            for frame in frames:
                socket_.send(frame)
            return 101
    except InvalidStatus as exc:
        return exc.response.status_code


@pytest.mark.parametrize(
    "headers",
    [
        None,  # a local process
        {"Origin": "http://127.0.0.1:9999"},  # a page on another port of this host
        {"Origin": "https://evil.example"},  # any page in the operator's browser
        {gate.KEY_HEADER: "guessed-key"},
    ],
    ids=["no-key", "same-host-page", "foreign-page", "wrong-key"],
)
def test_a_client_that_skips_the_proxy_is_refused_and_moves_nothing(
    app_client: TestClient, headers: dict[str, str] | None
) -> None:
    scene = services_of(app_client).scene
    before = drive_state(app_client)
    assert try_direct(scene.port, enable_click(scene), headers) == 403
    assert drive_state(app_client) == before == "switch_on_disabled"
    assert scene.state()["clients"] == []


def test_the_key_from_a_browser_is_refused_too(app_client: TestClient) -> None:
    """Even a page that learnt the key cannot use it: browsers always send an Origin."""
    scene = services_of(app_client).scene
    headers = {**scene.upstream_headers, "Origin": "http://127.0.0.1:8000"}
    assert try_direct(scene.port, enable_click(scene), headers) == 403
    assert drive_state(app_client) == "switch_on_disabled"


def test_the_same_click_through_the_proxy_enables_the_drive(app_client: TestClient) -> None:
    """The control: the frame above is the real click, and the proxy still passes it."""
    scene = services_of(app_client).scene
    app_client.post("/login", json={"token": "op-token"})
    headers = {"cookie": "cdpr_token=op-token", "origin": "http://testserver"}
    with app_client.websocket_connect("/scene", subprotocols=[PROTOCOL], headers=headers) as ws:
        ws.receive_bytes()
        for frame in enable_click(scene):
            ws.send_bytes(frame)
        deadline = time.monotonic() + WAIT_S
        while drive_state(app_client) == "switch_on_disabled" and time.monotonic() < deadline:
            time.sleep(0.05)
    assert drive_state(app_client) == "operation_enabled"


@pytest.mark.parametrize(
    "origin", ["http://127.0.0.1:9999", "http://evil.example", "null"], ids=str
)
def test_the_proxy_refuses_a_foreign_origin(app_client: TestClient, origin: str) -> None:
    from starlette.websockets import WebSocketDisconnect

    app_client.post("/login", json={"token": "op-token"})
    headers = {"cookie": "cdpr_token=op-token", "origin": origin}
    with (
        pytest.raises(WebSocketDisconnect) as refused,
        app_client.websocket_connect("/scene", subprotocols=[PROTOCOL], headers=headers),
    ):
        pass
    assert refused.value.code == 1008
    assert "cross-origin" in (refused.value.reason or "")


def test_the_plain_http_files_on_the_port_are_refused(app_client: TestClient) -> None:
    import urllib.error
    import urllib.request

    port = services_of(app_client).scene.port
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10)
    assert refused.value.code == 403
    assert gate.KEY_HEADER in refused.value.read().decode()


def test_a_stopped_scene_forgets_its_key(app_client: TestClient) -> None:
    scene = services_of(app_client).scene
    key = scene.upstream_headers[gate.KEY_HEADER]
    from websockets.datastructures import Headers

    assert gate.refusal(Headers({gate.KEY_HEADER: key})) is None
    scene.stop()
    assert "not this console's" in (gate.refusal(Headers({gate.KEY_HEADER: key})) or "")


def test_other_websocket_servers_are_not_gated() -> None:
    """The gate wraps viser's server only; the wrapper leaves any other handler alone."""
    import asyncio

    from websockets.asyncio.server import ServerConnection, serve

    gate.install()

    async def echo(connection: ServerConnection) -> None:
        await connection.send(await connection.recv())

    async def round_trip() -> str:
        async with serve(echo, "127.0.0.1", 0) as server:
            port = server.sockets[0].getsockname()[1]
            from websockets.asyncio.client import connect as aconnect

            async with aconnect(f"ws://127.0.0.1:{port}", proxy=None) as client:
                await client.send("hi")
                reply = await client.recv()
                return str(reply)

    assert asyncio.run(round_trip()) == "hi"


def test_the_key_is_never_logged_even_at_debug(
    app_client: TestClient, caplog: pytest.LogCaptureFixture
) -> None:
    """websockets logs every handshake header at debug; the key must not be among them."""
    scene = services_of(app_client).scene
    key = scene.upstream_headers[gate.KEY_HEADER]
    app_client.post("/login", json={"token": "op-token"})
    headers = {"cookie": "cdpr_token=op-token", "origin": "http://testserver"}
    with (
        caplog.at_level(logging.DEBUG),
        app_client.websocket_connect("/scene", subprotocols=[PROTOCOL], headers=headers) as ws,
    ):
        ws.receive_bytes()
    assert caplog.records, "nothing was logged: the check below would prove nothing"
    assert not [r for r in caplog.records if key in r.getMessage()]


def test_the_start_up_probe_names_a_port_that_admits_anyone() -> None:
    """What Scene.start raises if a viser version stops listening through the gated serve."""
    import threading

    from websockets.sync.server import ServerConnection, serve

    def hold(connection: ServerConnection) -> None:
        for _ in connection:  # until the probe closes
            pass

    with serve(hold, "127.0.0.1", 0) as open_server:
        threading.Thread(target=open_server.serve_forever, daemon=True).start()
        port = open_server.socket.getsockname()[1]
        with pytest.raises(RuntimeError, match="admitted a client without the proxy's key"):
            gate.verify_refuses(port)
        open_server.shutdown()
