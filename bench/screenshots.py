"""Screenshots of the console's main views, taken in a real browser, into docs/screenshots/.

    .venv/bin/python bench/screenshots.py [--out docs/screenshots]

Starts the console (real time, so a run can be caught moving) on temporary folders and
free loopback ports, drives it with Debian's Chromium like an operator, and saves PNGs.
Prints each file with the time it took. It is not a test: it asserts nothing.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.e2e.harness import (  # noqa: E402
    Console,
    SceneClient,
    launch_client,
    running_console,
    wait_for,
)

TOO_FAST = {
    "name": "too_fast",
    "waypoints": [
        {"x_mm": 300.0, "y_mm": 1000.0, "label": "left"},
        {"x_mm": 1700.0, "y_mm": 1000.0, "dwell_s": 1.0, "label": "right"},
        {"x_mm": 1000.0, "y_mm": 600.0, "label": "low"},
    ],
    "profile": {"kind": "trapezoid", "v_max_mm_s": 420.0, "a_max_mm_s2": 400.0},
}
INSPECTION = {
    "name": "east_wall_defects",
    "waypoints": [
        {"x_mm": 400.0, "y_mm": 1100.0, "dwell_s": 1.0, "label": "tube 5 weld"},
        {"x_mm": 1500.0, "y_mm": 1150.0, "dwell_s": 1.0, "label": "tube 19 bulge"},
        {"x_mm": 1300.0, "y_mm": 600.0, "dwell_s": 1.0, "label": "tube 17 pit"},
        {"x_mm": 600.0, "y_mm": 500.0, "dwell_s": 1.0, "label": "tube 8 crack"},
    ],
    "profile": {"kind": "trapezoid", "v_max_mm_s": 200.0, "a_max_mm_s2": 200.0},
}


class Shooter:
    def __init__(self, client: SceneClient, out: Path) -> None:
        self.client = client
        self.out = out
        self.t0 = time.monotonic()

    def shot(self, name: str, settle_s: float = 1.5) -> None:
        time.sleep(settle_s)  # let the software renderer draw the last change
        path = self.out / f"{name}.png"
        self.client.page.screenshot(path=str(path))
        print(f"{time.monotonic() - self.t0:7.1f} s  {path}", flush=True)

    def close_notices(self) -> None:
        for button in self.client.frame.locator(".mantine-Notification-closeButton").all():
            with contextlib.suppress(Exception):  # a notice that closed by itself meanwhile
                button.click(timeout=2000)


def choose(client: SceneClient, label: str, option: str) -> None:
    """Pick ``option`` in the viser dropdown labelled ``label``."""
    client.frame.get_by_label(label, exact=True).click()
    client.frame.get_by_role("option", name=option).first.click()


def run_state(console: Console) -> dict[str, Any]:
    runs = console.api("GET", "/api/v1/runs")["runs"]
    return dict(runs[0]) if runs else {}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "screenshots")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    from playwright.sync_api import sync_playwright

    with (
        tempfile.TemporaryDirectory() as tmp,
        running_console(Path(tmp), clock="realtime") as console,
        sync_playwright() as playwright,
    ):
        console.api("POST", "/api/v1/missions", INSPECTION)
        console.api("POST", "/api/v1/missions", TOO_FAST)
        client = SceneClient(console, launch_client(playwright, Path(tmp) / "profile"))
        client.wait_ready()
        shoot = Shooter(client, args.out)
        shoot.close_notices()  # the software-WebGL notice
        shoot.shot("01_page_and_scene")
        choose(client, "Shade by", "lowest mode")  # the sway's lowest natural frequency
        client.frame.get_by_text("lowest natural frequency of the platform").first.wait_for()
        shoot.shot("18_lowest_mode_shading")
        choose(client, "Shade by", "tension margin")

        for x_mm, y_mm in ((500.0, 1000.0), (1400.0, 1100.0), (1200.0, 600.0)):
            n = len(console.scene_state()["draft"]["waypoints"])
            client.click_wall(x_mm, y_mm)
            wait_for("a waypoint", lambda n=n: len(console.scene_state()["draft"]["waypoints"]) > n)
        client.click_wall(1850.0, 150.0)  # low in a corner: a driven cable would go slack
        client.frame.get_by_text("Waypoint refused").first.wait_for()
        shoot.shot("02_click_refused")
        shoot.close_notices()
        client.button("Plan preview").click()
        wait_for("the preview", lambda: console.scene_state()["preview"])
        client.frame.get_by_text("ready to dispatch").first.wait_for()
        client.frame.locator("text=Plan preview").first.scroll_into_view_if_needed()
        shoot.shot("03_clicked_plan")
        client.tab("Curves")
        shoot.shot("04_curves")

        client.tab("Missions")
        client.button("Refresh lists").click()
        choose(client, "Saved missions", "too_fast")
        client.button("Open").click()
        client.tab("Plan")
        client.button("Plan preview").click()
        client.frame.get_by_text("Infeasible").first.wait_for()
        client.frame.get_by_text("Violations").first.scroll_into_view_if_needed()
        shoot.shot("05_infeasible_violations")
        shoot.close_notices()

        client.tab("Missions")
        choose(client, "Saved missions", "east_wall_defects")
        client.button("Replay").click()
        client.tab("Plan")
        shoot.shot("06_replay_animation", settle_s=4.0)

        client.tab("Run")
        client.button("Enable").click()
        wait_for(
            "enabled", lambda: console.api("GET", "/api/v1/drive")["state"] == "operation_enabled"
        )
        client.button("Home").click()
        wait_for("homed", lambda: console.api("GET", "/api/v1/drive")["homed"])
        client.button("Dispatch previewed plan").click()
        wait_for("running", lambda: run_state(console).get("progress", 0) > 0.3, timeout_s=90)
        shoot.shot("07_run_live", settle_s=0.5)
        wait_for(
            "the run to end",
            lambda: run_state(console).get("state") in ("completed", "aborted", "faulted"),
            timeout_s=120,
        )
        shoot.shot("08_run_done_events", settle_s=2.0)
        shoot.close_notices()

        run_id = run_state(console)["run_id"]
        client.page.locator(f"#runs tr[data-run-id='{run_id}']").click()
        client.page.get_by_text("Defects captured").wait_for()
        shoot.shot("09_page_run_report")

        client.tab("Missions")
        client.button("Refresh lists").click()
        time.sleep(1.0)
        client.frame.get_by_label("Past runs", exact=True).click()
        client.frame.get_by_role("option").filter(has_text=f" · {run_id[:8]}").first.click()
        client.button("Replay run (measured over planned)").click()
        client.frame.get_by_text("Replaying run").first.wait_for()
        shoot.shot("10_run_replay", settle_s=4.0)

        client.page.click("#estop")  # the header's stop: latched until acknowledged
        client.page.locator("#latch", has_text="LATCHED").wait_for()
        shoot.shot("11_page_estop_latched")
        client.close()


if __name__ == "__main__":
    main()
