"""Driving the real console in a real browser: the app in a uvicorn subprocess on free
loopback ports, and Debian's Chromium through Playwright, one browser context per client.

Shared by the e2e tests and ``bench/screenshots.py``. Waits are bounded polls, never
timed assertions.
"""

from __future__ import annotations

import json
import math
import subprocess
import urllib.error
import urllib.request
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from tests.support import console_process
from tests.support.console_process import ROOT as ROOT
from tests.support.console_process import ConsoleFolders
from tests.support.console_process import free_port as free_port

CHROMIUM = Path("/usr/bin/chromium")
# From /work/shared/spec/VISER_NOTES.md: the system browser, software WebGL, no network.
BROWSER_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
OPERATOR_TOKEN = "e2e-operator-token"
VIEWER_TOKEN = "e2e-viewer-token"
VIEWPORT = {"width": 1280, "height": 800}
# Bounded waits, generous because the machine may be shared: a software renderer on a
# busy 2-CPU box can take tens of seconds to draw one frame of the scene.
UI_TIMEOUT_MS = 120_000
SERVER_TIMEOUT_S = 120.0
T = TypeVar("T")


def ensure_chromium() -> Path:
    """Debian's Chromium, installed with apt when it is missing (never skipped)."""
    if not CHROMIUM.exists():
        subprocess.run(["apt-get", "update"], check=True)
        subprocess.run(["apt-get", "install", "-y", "chromium"], check=True)
    if not CHROMIUM.exists():
        raise RuntimeError(f"{CHROMIUM} is still missing after apt-get install chromium")
    return CHROMIUM


def wait_for(what: str, probe: Callable[[], T | None], timeout_s: float = SERVER_TIMEOUT_S) -> T:
    """Poll ``probe`` until it returns something truthy; TimeoutError naming ``what``."""
    return console_process.wait_for(what, probe, timeout_s)


class ApiError(Exception):
    def __init__(self, status: int, body: Any) -> None:
        super().__init__(f"HTTP {status}: {body}")
        self.status = status
        self.body = body


@dataclass
class Console:
    """The running console: its URL and a small REST client."""

    base_url: str
    data_dir: Path
    log_path: Path

    def api(self, method: str, path: str, body: Any = None, token: str = OPERATOR_TOKEN) -> Any:
        data = None if body is None else json.dumps(body).encode()
        request = urllib.request.Request(self.base_url + path, data=data, method=method)
        request.add_header("Authorization", f"Bearer {token}")
        if data is not None:
            request.add_header("Content-Type", "application/json")
        try:
            with urllib.request.urlopen(request, timeout=30) as response:
                raw = response.read()
        except urllib.error.HTTPError as exc:
            raise ApiError(exc.code, exc.read().decode(errors="replace")) from None
        return json.loads(raw) if raw else None

    def scene_state(self) -> dict[str, Any]:
        state: dict[str, Any] = self.api("GET", "/scene/state")
        return state

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")


def acknowledged(console: Console) -> bool:
    """Acknowledge a latched emergency stop (POST /drive/reset) if there is one; False while
    it is refused because the platform is still coming to rest (poll it with wait_for)."""
    if console.api("GET", "/api/v1/drive")["estop_latched_at"] is None:
        return True
    try:
        console.api("POST", "/api/v1/drive/reset")
    except ApiError as exc:
        if exc.status != 409:
            raise
    return console.api("GET", "/api/v1/drive")["estop_latched_at"] is None


@contextmanager
def running_console(
    workdir: Path, clock: str = "simulated", *, scene: bool = True
) -> Iterator[Console]:
    """The real app (create_app) under uvicorn in a subprocess, on temporary folders
    (``scene=False``: without the 3D scene, for tests of the page alone)."""
    folders = ConsoleFolders.create(workdir)
    tokens = {OPERATOR_TOKEN: "operator", VIEWER_TOKEN: "viewer"}
    log_path = workdir / "console.log"
    with console_process.running_console(
        folders, tokens, clock=clock, scene=scene, log_path=log_path
    ) as process:
        yield Console(process.base_url, folders.data, log_path)


class SceneClient:
    """One operator's browser context on the console page, signed in."""

    def __init__(self, console: Console, context: Any, token: str = OPERATOR_TOKEN) -> None:
        self.console = console
        self.context = context
        self.page = context.pages[0] if context.pages else context.new_page()
        self.page.goto(console.base_url + "/")
        self.page.fill("#token", token)
        self.page.click("#login-form button[type=submit]")
        self.frame = self.page.frame_locator("#scene")
        self.client_id: int | None = None

    def wait_ready(self, known_ids: set[int] = frozenset()) -> dict[str, Any]:  # type: ignore[assignment]
        """Wait until the server lists this client with the home camera and the canvas is up."""
        self.frame.locator("canvas").first.wait_for()

        def settled() -> dict[str, Any] | None:
            state = self.console.scene_state()
            home = state["home_camera"]
            for camera in state["clients"]:
                if camera["client_id"] in known_ids:
                    continue
                same = all(
                    math.isclose(a, b, abs_tol=1e-6)
                    for a, b in zip(camera["position"] + camera["look_at"],
                                    home["position"] + home["look_at"], strict=True)
                ) and math.isclose(camera["fov_rad"], home["fov_rad"], abs_tol=1e-6)  # fmt: skip
                box = self.canvas_box()
                if same and box and abs(box["width"] - camera["image_width"]) <= 2:
                    return camera
            return None

        camera = wait_for("the scene client to settle on the home camera", settled)
        self.client_id = camera["client_id"]
        self.frame.get_by_role("button", name="Plan preview").wait_for()
        return camera

    def canvas_box(self) -> dict[str, float] | None:
        box: dict[str, float] | None = self.frame.locator("canvas").first.bounding_box()
        return box

    def camera(self) -> dict[str, Any]:
        for camera in self.console.scene_state()["clients"]:
            if camera["client_id"] == self.client_id:
                return dict(camera)
        raise KeyError(f"client {self.client_id} is not connected")

    def wall_pixel(self, x_mm: float, y_mm: float) -> tuple[float, float]:
        """Where the wall point (x, y) mm appears on the page, from the client's own camera
        (square on to the wall: a pinhole projection along -z)."""
        camera = self.camera()
        box = self.canvas_box()
        assert box is not None
        cx, cy, distance = camera["position"]
        lx, ly, _ = camera["look_at"]
        assert math.isclose(cx, lx, abs_tol=1e-9) and math.isclose(cy, ly, abs_tol=1e-9)
        focal_px = (camera["image_height"] / 2) / math.tan(camera["fov_rad"] / 2)
        u = camera["image_width"] / 2 + focal_px * (x_mm / 1000.0 - cx) / distance
        v = camera["image_height"] / 2 - focal_px * (y_mm / 1000.0 - cy) / distance
        return (
            box["x"] + u * box["width"] / camera["image_width"],
            box["y"] + v * box["height"] / camera["image_height"],
        )

    def dismiss_notices(self) -> None:
        """Close the scene's notifications (they stack over the wall's left side) and wait
        until they are gone: a closing one still takes the clicks under it."""
        self.frame.locator(".mantine-Notification-closeButton").evaluate_all(
            "buttons => buttons.forEach((b) => b.click())"
        )
        notices = self.frame.locator(".mantine-Notification-root")
        wait_for("the notifications to close", lambda: notices.count() == 0)

    def click_wall(self, x_mm: float, y_mm: float) -> None:
        self.dismiss_notices()
        u, v = self.wall_pixel(x_mm, y_mm)
        self.page.mouse.click(u, v)

    def drag_wall(self, start_mm: tuple[float, float], end_mm: tuple[float, float]) -> None:
        """Press at one wall point (a marker there), move in steps, release at another."""
        self.dismiss_notices()
        u0, v0 = self.wall_pixel(*start_mm)
        u1, v1 = self.wall_pixel(*end_mm)
        mouse = self.page.mouse
        mouse.move(u0, v0)
        mouse.down()
        steps = 20
        for i in range(1, steps + 1):
            mouse.move(u0 + (u1 - u0) * i / steps, v0 + (v1 - v0) * i / steps)
            self.page.wait_for_timeout(40)  # viser throttles drag updates to about 20 Hz
        self.page.wait_for_timeout(300)
        mouse.up()

    def button(self, name: str) -> Any:
        return self.frame.get_by_role("button", name=name, exact=True)

    def tab(self, name: str) -> None:
        self.frame.get_by_role("tab", name=name).click()

    def close(self) -> None:
        self.context.close()


def launch_client(playwright: Any, profile_dir: Path) -> Any:
    """A fresh persistent browser context (its own cookies and storage: one operator)."""
    context = playwright.chromium.launch_persistent_context(
        str(profile_dir),
        executable_path=str(ensure_chromium()),
        headless=True,
        args=BROWSER_ARGS,
        viewport=VIEWPORT,
    )
    context.set_default_timeout(UI_TIMEOUT_MS)
    return context


def pixel_std(png: bytes) -> float:
    """Standard deviation of the grey levels of a PNG: 0 for a blank image."""
    import imageio.v3 as iio
    import numpy as np

    image = np.asarray(iio.imread(png), dtype=np.float64)
    grey = image[..., :3].mean(axis=-1) if image.ndim == 3 else image
    return float(grey.std())
