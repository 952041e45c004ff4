"""The scene as an operator meets it (issue 18), in a real browser: the map keeps its colours
under the pointer, the Run tab's buttons hold still during a run, the drive is shown in words,
the run's progress is shown once and is the dispatcher's, and Clear all leaves no path behind.

A console of its own on the real-time clock, so that a run lasts long enough to be paused.
What the server did is asserted on the server side (/scene/state, REST), as VISER_NOTES
advises; what the operator sees, in the page.
"""

from __future__ import annotations

import io
import re
from typing import Any

from tests.e2e.fixtures import own_console, scene_client_on
from tests.e2e.harness import (
    Console,
    SceneClient,
    wait_for,
)

FRAMES = "() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)))"
PERCENT = re.compile(r"\d\s?%")
LONG_DWELLS = {
    "name": "long_dwells",
    "waypoints": [
        {"x_mm": 900.0, "y_mm": 700.0, "dwell_s": 30.0, "label": "a"},
        {"x_mm": 1500.0, "y_mm": 1100.0, "dwell_s": 30.0, "label": "b"},
        {"x_mm": 900.0, "y_mm": 1100.0, "dwell_s": 30.0, "label": "c"},
    ],
    "profile": {"kind": "trapezoid", "v_max_mm_s": 200.0, "a_max_mm_s2": 200.0},
}


live_console = own_console("ux", clock="realtime")
scene_client = scene_client_on("live_console")


def scene_frame(client: SceneClient) -> Any:
    frame = client.page.locator("#scene").element_handle().content_frame()
    assert frame is not None
    return frame


def grey(png: bytes) -> Any:
    import imageio.v3 as iio
    import numpy as np

    image = np.asarray(iio.imread(io.BytesIO(png)), dtype=np.float64)
    return image[..., :3].mean(axis=-1)


def settled_shot(client: SceneClient, clip: dict[str, float]) -> Any:
    """A screenshot of ``clip`` once two in a row, a couple of frames apart, are the same."""
    frame = scene_frame(client)
    shots = [client.page.screenshot(clip=clip)]

    def same() -> bool:
        frame.evaluate(FRAMES)
        shots.append(client.page.screenshot(clip=clip))
        return shots[-1] == shots[-2]

    wait_for("the scene to stop changing", same)
    return grey(shots[-1])


def test_hovering_over_the_wall_keeps_the_map_readable(scene_client: SceneClient) -> None:
    """viser outlined the clickable map under the pointer: a yellow tint over all of it."""
    import numpy as np

    client = scene_client
    client.dismiss_notices()
    u, v = client.wall_pixel(1000.0, 1000.0)
    clip = {"x": u - 120, "y": v - 120, "width": 240, "height": 240}
    box = client.canvas_box()
    assert box is not None
    client.page.mouse.move(box["x"] + box["width"] + 5, box["y"] + 5)  # off the scene
    before = settled_shot(client, clip)
    client.page.mouse.move(u, v)
    frame = scene_frame(client)
    cursors = "() => Array.from(document.querySelectorAll('canvas'), (c) => c.style.cursor)"
    # The pointer is over a clickable node once the client shows the hand on its canvas.
    wait_for("the hover", lambda: "pointer" in frame.evaluate(cursors))
    hovering = settled_shot(client, clip)
    changed = float(np.abs(hovering - before).mean())
    # viser's hover tint changed this patch by about 40 grey levels; a software renderer
    # on a busy machine redraws it with a few levels of noise (up to 3.5 seen).
    assert changed < 10.0, f"the map changed by {changed:.1f} grey levels under the pointer"


def visible_figures(client: SceneClient) -> list[str]:
    texts = client.frame.get_by_text(PERCENT).all()
    return [t.inner_text() for t in texts if t.is_visible()]


def test_a_run_holds_its_buttons_still_and_speaks_in_words(
    live_console: Console, scene_client: SceneClient
) -> None:
    console, client = live_console, scene_client
    client.tab("Run")
    client.frame.get_by_text("Drive off", exact=True).first.wait_for()
    dispatch = client.button("Dispatch previewed plan")
    assert dispatch.is_disabled()  # nothing previewed, the drive off
    buttons = ("Pause", "Abort", "Enable", "EMERGENCY STOP", "Dispatch previewed plan")
    before = {name: client.button(name).bounding_box() for name in buttons}

    # A mission with long dwells, so that the run is still going when Pause is pressed.
    console.api("POST", "/api/v1/missions", LONG_DWELLS)
    client.tab("Missions")
    client.button("Refresh lists").click()
    client.frame.get_by_label("Saved missions", exact=True).click()
    client.frame.get_by_role("option", name=LONG_DWELLS["name"]).first.click()
    client.button("Open").click()
    wait_for("the mission", lambda: console.scene_state()["draft"]["name"] == LONG_DWELLS["name"])
    client.tab("Plan")
    client.button("Plan preview").click()
    preview = wait_for("the preview", lambda: console.scene_state()["preview"])
    assert preview["feasible"]
    client.tab("Run")
    client.button("Enable").click()
    client.frame.get_by_text("Ready, not homed", exact=True).first.wait_for()
    assert dispatch.is_disabled()
    client.button("Home").click()
    client.frame.get_by_text("Ready", exact=True).first.wait_for()
    dispatch.click()  # enabled now: Playwright waits until it is

    def current() -> dict[str, Any] | None:
        runs = console.api("GET", "/api/v1/runs")["runs"]
        return runs[0] if runs and runs[0]["plan_id"] == preview["plan_id"] else None

    def on_mission() -> dict[str, Any] | None:
        run = current()
        return run if run is not None and run["progress"] > 0.05 else None

    run = wait_for("the run on its mission", on_mission)
    client.button("Pause").click()
    wait_for(
        "the pause",
        lambda: console.api("GET", f"/api/v1/runs/{run['run_id']}")["state"] == "paused",
    )
    rest = console.api("GET", f"/api/v1/runs/{run['run_id']}")["progress"]
    figure = f"{100 * rest:.0f} %"
    client.frame.get_by_text(re.compile(rf"progress {figure}")).first.wait_for()
    assert len(visible_figures(client)) == 1, visible_figures(client)  # one figure, REST's
    during = {name: client.button(name).bounding_box() for name in buttons}
    assert during == before, "a button moved during the run"

    client.button("Abort").click()
    wait_for(
        "the run's end",
        lambda: console.api("GET", f"/api/v1/runs/{run['run_id']}")["state"] == "aborted",
    )
    assert console.scene_state()["measured_points"] > 0  # the path it took is drawn
    client.tab("Plan")
    client.button("Clear all").click()

    def cleared() -> bool:
        state = console.scene_state()
        return not state["draft"]["waypoints"] and state["preview"] is None

    wait_for("an empty draft", cleared)
    state = console.scene_state()
    assert state["measured_points"] == 0 and state["replayed_points"] == 0
    # Nothing selected, nothing to delete: the scene's state says so first, the button's
    # disabled flag reaches the browser a message later.
    wait_for("Delete to be disabled", client.button("Delete").is_disabled)
