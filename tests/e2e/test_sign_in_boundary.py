"""The sign-in boundary in a real browser: a page on another port of the same host cannot
use the operator's cookie, and over plain http from another machine the sign-in says why
it cannot work instead of looping."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import pytest

from tests.e2e.harness import (
    BROWSER_ARGS,
    OPERATOR_TOKEN,
    UI_TIMEOUT_MS,
    VIEWPORT,
    ApiError,
    Console,
    acknowledged,
    ensure_chromium,
    free_port,
    launch_client,
    wait_for,
)

# What the probe ran from http://127.0.0.1:<another port>: a no-cors POST with the
# cookie, and the telemetry socket over the cookie.
ATTACK = """<!doctype html><meta charset="utf-8"><title>elsewhere</title><script>
window.result = {posted: false, frames: 0, closed: null};
const console_ = "127.0.0.1:%(port)d";
fetch("http://" + console_ + "/api/v1/drive/disable",
      {method: "POST", credentials: "include", mode: "no-cors"})
  .then(() => { window.result.posted = true; }, () => { window.result.posted = true; });
const socket = new WebSocket("ws://" + console_ + "/api/v1/telemetry");
socket.onmessage = () => { window.result.frames += 1; };
socket.onclose = (event) => { window.result.closed = event.code; };
</script>"""


@pytest.fixture
def elsewhere(console: Console) -> Iterator[str]:
    """A page of another origin on the same host: another loopback port."""
    port = int(console.base_url.rsplit(":", 1)[1])
    body = (ATTACK % {"port": port}).encode()

    class Page(BaseHTTPRequestHandler):
        def do_GET(self) -> None:  # noqa: N802  (http.server's name)
            self.send_response(200)
            self.send_header("Content-Type", "text/html; charset=utf-8")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args: Any) -> None:
            pass

    server = ThreadingHTTPServer(("127.0.0.1", free_port()), Page)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}/"
    server.shutdown()
    server.server_close()


def sign_in(page: Any, url: str) -> None:
    page.goto(url)
    page.fill("#token", OPERATOR_TOKEN)
    page.click("#login-form button[type=submit]")


def test_a_page_on_another_port_cannot_use_the_cookie(
    console: Console, playwright: Any, tmp_path: Path, elsewhere: str
) -> None:
    if console.api("GET", "/api/v1/drive")["estop_latched_at"]:  # an earlier test's stop
        console.api("POST", "/api/v1/drive/reset")
    console.api("POST", "/api/v1/drive/enable")
    context = launch_client(playwright, tmp_path / "profile")
    try:
        page = context.new_page()
        sign_in(page, console.base_url + "/")
        page.locator("#session", has_text="operator").wait_for()
        attacker = context.new_page()
        attacker.goto(elsewhere)
        result = wait_for(
            "the other page's attempts",
            lambda: (
                (r := attacker.evaluate("window.result"))["posted"]
                and (r["closed"] is not None or r["frames"] > 0)
                and r
            ),
        )
        assert result["frames"] == 0 and result["closed"] != 1000, result
        assert console.api("GET", "/api/v1/drive")["state"] == "operation_enabled"
        # The console's own page still can (same origin): its e-stop button, a cookie POST.
        page.click("#estop")
        page.locator("#latch", has_text="EMERGENCY STOP LATCHED").wait_for()
    finally:
        context.close()
        with contextlib.suppress(ApiError):
            console.api("POST", "/api/v1/drive/disable")
        wait_for("the latch acknowledged", lambda: acknowledged(console))


def test_plain_http_from_another_machine_says_why_sign_in_cannot_work(
    console: Console, playwright: Any, tmp_path: Path
) -> None:
    # The browser reaches the console by a name that is not loopback, over plain http.
    port = int(console.base_url.rsplit(":", 1)[1])
    context = playwright.chromium.launch_persistent_context(
        str(tmp_path / "profile"),
        executable_path=str(ensure_chromium()),
        headless=True,
        args=[*BROWSER_ARGS, "--host-resolver-rules=MAP console.plant.test 127.0.0.1"],
        viewport=VIEWPORT,
    )
    context.set_default_timeout(UI_TIMEOUT_MS)
    try:
        page = context.pages[0] if context.pages else context.new_page()
        sign_in(page, f"http://console.plant.test:{port}/")
        error = page.locator("#login-error", has_text="only over https")
        error.wait_for()
        assert "CDPR_TLS=self_signed" in error.inner_text()
        assert page.locator("#login").is_visible()  # still the sign-in, with the reason
        assert "session ended" not in error.inner_text()
    finally:
        context.close()
