"""The report's pictures in a real browser: thumbnails load, a click opens the picture large
with the target marked and the tube numbers along its edge; screenshots for a person to see
(kept in the test's folder; docs/screenshots/12_report_captures.png and 13_capture_large.png
were taken this way)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tests.e2e.harness import Console, SceneClient, launch_client, wait_for

MISSION = {
    "name": "camera_e2e",
    "waypoints": [
        {"x_mm": 400, "y_mm": 1150, "dwell_s": 0.3, "label": "tube 71 pitting"},
        {"x_mm": 1000, "y_mm": 700, "dwell_s": 0.3, "label": "tube 79 weld"},
        {"x_mm": 1800, "y_mm": 1250, "dwell_s": 0.3, "label": "tube 89 scale"},
    ],
    "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 400},
}


def _run_with_pictures(console: Console) -> str:
    plan = console.api("POST", "/api/v1/plans", {"mission": MISSION})
    wait_for("the drive ready", lambda: _ready(console))
    run = console.api("POST", "/api/v1/runs", {"plan_id": plan["plan_id"]})
    run_id: str = run["run_id"]

    def stored() -> bool:
        listed = console.api("GET", f"/api/v1/runs/{run_id}/captures")["captures"]
        return len(listed) == 3 and all(c["state"] == "stored" for c in listed)

    wait_for("the run's three pictures", stored)
    wait_for(
        "the run to end",
        lambda: console.api("GET", f"/api/v1/runs/{run_id}")["state"] == "completed",
    )
    return run_id


def _ready(console: Console) -> bool:
    drive = console.api("GET", "/api/v1/drive")
    if drive["state"] != "operation_enabled":
        console.api("POST", "/api/v1/drive/enable")
    if not console.api("GET", "/api/v1/drive")["homed"]:
        console.api("POST", "/api/v1/drive/home")
    return bool(console.api("GET", "/api/v1/drive")["homed"])


def test_the_report_shows_thumbnails_and_opens_the_picture_marked(
    console: Console, playwright: Any, tmp_path: Path
) -> None:
    run_id = _run_with_pictures(console)
    client = SceneClient(console, launch_client(playwright, tmp_path / "profile"))
    try:
        page = client.page
        # The runs table is redrawn every second: a click event needs no stable element.
        page.locator(f"#runs tr[data-run-id='{run_id}']").dispatch_event("click")
        thumbs = page.locator(".capture-thumb img")
        thumbs.nth(2).wait_for()
        wait_for(
            "the thumbnails to load",
            lambda: (
                page.evaluate(
                    "() => [...document.querySelectorAll('.capture-thumb img')]"
                    ".every((img) => img.complete && img.naturalWidth === 320)"
                )
                or None
            ),
        )
        assert thumbs.count() == 3
        assert page.locator(".capture-sharp").count() == 3  # at rest on each dwell
        page.locator("aside").screenshot(path=str(tmp_path / "12_report_captures.png"))

        thumbs.nth(1).click()
        large = page.locator("#capture-view img")
        large.wait_for()
        wait_for(
            "the large picture to load",
            lambda: (
                page.evaluate(
                    "() => { const i = document.querySelector('#capture-view img');"
                    " return i.complete && i.naturalWidth === 1280; }"
                )
                or None
            ),
        )
        numbers = page.locator("#capture-view .tube-number").all_text_contents()
        assert "tube 79" in numbers  # the weld's tube, along the edge
        assert page.locator("#capture-view circle.target-ring").count() == 1
        assert "rear · tube 79" in page.locator("#capture-view figcaption").inner_text()
        page.screenshot(path=str(tmp_path / "13_capture_large.png"))
        page.locator("#capture-view .capture-close").click()
        wait_for(
            "the view to close",
            lambda: page.evaluate("() => !document.getElementById('capture-view').open") or None,
        )
    finally:
        client.close()
    print(f"screenshots in {tmp_path}")


def test_the_scene_draws_the_footprints_and_shows_the_latest_picture(
    console: Console, playwright: Any, tmp_path: Path
) -> None:
    client = SceneClient(console, launch_client(playwright, tmp_path / "scene"))
    try:
        client.wait_ready()
        _run_with_pictures(console)  # the scene was open while the run took its pictures
        client.tab("Run")
        caption = client.frame.get_by_text("tube 89 scale")  # the last waypoint's picture
        caption.first.wait_for()
        image = client.frame.locator("img").last
        image.wait_for()
        wait_for(
            "the camera panel's image",
            lambda: image.evaluate("(i) => i.complete && i.naturalWidth === 320") or None,
        )
        image.scroll_into_view_if_needed()
        client.page.wait_for_timeout(1500)  # the software renderer draws the last change
        client.page.screenshot(path=str(tmp_path / "14_scene_camera.png"))
    finally:
        client.close()
    print(f"screenshots in {tmp_path}")
