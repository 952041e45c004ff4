"""The scene's proxy under a real uvicorn: a browser that goes away (a closed tab, a dropped
network) ends its proxied socket quietly, with no traceback in the console's log."""

from __future__ import annotations

import socket
from collections.abc import Iterator
from pathlib import Path

import pytest
import viser
from websockets.sync.client import ClientConnection, connect

from tests.app.scene.test_scene_gate import CAMERA
from tests.e2e.harness import OPERATOR_TOKEN, Console, running_console, wait_for

PROTOCOL = f"viser-v{viser.__version__}"


@pytest.fixture(scope="module")
def console(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Console]:
    with running_console(tmp_path_factory.mktemp("console")) as running:
        yield running


def open_scene(console: Console) -> ClientConnection:
    """The scene's socket as the browser opens it: cookie, own Origin, viser's subprotocol."""
    socket_ = connect(
        console.base_url.replace("http", "ws", 1) + "/scene",
        subprotocols=[PROTOCOL],  # type: ignore[list-item]
        additional_headers={"Cookie": f"cdpr_token={OPERATOR_TOKEN}"},
        origin=console.base_url,  # type: ignore[arg-type]
        open_timeout=30,
        proxy=None,
    )
    socket_.recv(timeout=30)  # the scene's replay has started
    socket_.send(CAMERA)  # viser counts the client from its first camera report
    wait_for("viser to count the client", lambda: console.scene_state()["clients"])
    return socket_


def gone(console: Console) -> bool:
    return not console.scene_state()["clients"]


def test_a_closed_tab_leaves_no_traceback(console: Console) -> None:
    socket_ = open_scene(console)
    socket_.close()  # a clean close frame, as a closed tab sends
    wait_for("viser to drop the client", lambda: gone(console))
    assert "Traceback" not in console.log(), console.log()


def test_a_dropped_connection_leaves_no_traceback(console: Console) -> None:
    socket_ = open_scene(console)
    # No close frame: the TCP connection just ends, while viser is still sending.
    socket_.socket.shutdown(socket.SHUT_RDWR)
    socket_.socket.close()
    wait_for("viser to drop the client", lambda: gone(console))
    # One more round trip through the proxy: the first one's teardown is logged by now.
    open_scene(console).close()
    wait_for("viser to drop the client", lambda: gone(console))
    log = console.log()
    assert "Exception in ASGI application" not in log, log
    assert "Traceback" not in log, log


def test_the_log_read_above_is_the_servers(console: Console) -> None:
    """Else "no traceback in the log" would hold for want of a log."""
    assert Path(console.log_path).is_file()
    assert "Uvicorn running" in console.log() or "Application startup complete" in console.log()


def test_the_scene_knows_the_signed_in_name_behind_each_client(console: Console) -> None:
    """The proxy sends the cookie's principal upstream, so the scene's writes (dispatch,
    estop, drive commands, saves) are recorded under a name, not 'unknown'."""
    socket_ = open_scene(console)
    try:
        names = console.scene_state()["operators"]
        assert names == ["operator (token 1)"], names
    finally:
        socket_.close()
    wait_for("viser to drop the client", lambda: gone(console))
