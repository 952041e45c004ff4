"""The plant in the scene, in a real browser (issue 11): tube numbers drawn at their tubes,
an elevation scale in metres, the station named, and a click on the wall told as
'rear · tube 87 · EL 32.514 m' in the message line and in the new waypoint's label.

viser offers click events only (no hover), so the address is told on a click.
"""

from __future__ import annotations

import io
from typing import Any

from cdpr_core import Plant, RobotConfig, describe_point, wall_to_frame_mm
from tests.e2e.fixtures import own_console, scene_client_on
from tests.e2e.harness import (
    ROOT,
    Console,
    SceneClient,
    wait_for,
)

ROBOT = RobotConfig.load(ROOT / "missions" / "robot.json")
PLANT = Plant.load(ROOT / "missions" / "plant.json", ROBOT)
TUBE_LABEL_Y_MM = -70.0  # app.scene.view: tube numbers just below the frame


console = own_console("plant")
client = scene_client_on("console")


def _patch(client: SceneClient, u: float, v: float, half_w: float, half_h: float) -> Any:
    """The grey levels of the page around (u, v) px, once the renderer has settled."""
    import imageio.v3 as iio
    import numpy as np

    clip = {"x": u - half_w, "y": v - half_h, "width": 2 * half_w, "height": 2 * half_h}
    client.page.wait_for_timeout(500)
    image = np.asarray(iio.imread(io.BytesIO(client.page.screenshot(clip=clip))), dtype=float)
    return image[..., :3].mean(axis=-1)


def _has_label(patch: Any) -> bool:
    """A viser label: a white box with dark text (the wall is mid grey, never either)."""
    return bool((patch > 225).sum() >= 20 and (patch < 90).sum() >= 5)


def test_tube_numbers_stand_at_their_tubes_and_the_scale_reads_metres(
    console: Console, client: SceneClient
) -> None:
    # viser draws labels in WebGL, not as page text: they are found by their pixels.
    client.dismiss_notices()
    for tube in (70, 80, 90):
        x_mm = float(wall_to_frame_mm(PLANT, "rear", tube, 31_500.0)[0])

        def numbered(x_mm: float = x_mm) -> bool:
            # Where the tube is, from the client's camera as it is now: the scene places
            # its camera after the page loads, later on a loaded machine.
            u, v = client.wall_pixel(x_mm, TUBE_LABEL_Y_MM)
            return _has_label(_patch(client, u, v + 8, 7, 6))

        # The number hangs below its tube's axis, just under the frame. The label's box can
        # be drawn before its glyphs on a loaded machine (a CI run saw a blank white box),
        # so the number is waited for, within a bound.
        wait_for(f"the number under tube {tube}", numbered, timeout_s=20)
    # 76.2 mm tubes at this view are too narrow to number each: every fifth only.
    x_72 = float(wall_to_frame_mm(PLANT, "rear", 72, 31_500.0)[0])
    u, v = client.wall_pixel(x_72, TUBE_LABEL_Y_MM)
    assert not _has_label(_patch(client, u, v + 8, 4, 6))
    # EL 32.0 m is y = 500 mm at this station; its number starts right of the tick.
    u, v = client.wall_pixel(70.0, 500.0)
    assert _has_label(_patch(client, u + 25, v, 20, 5))
    u, v = client.wall_pixel(70.0, 250.0)  # no number at EL 31.75 m
    assert not _has_label(_patch(client, u + 25, v, 20, 5))
    labels = console.scene_state()["wall_labels"]
    assert labels["tubes"][:3] == [30, 35, 40] and "EL 32.0 m" in labels["elevations"]


def _visible_text(client: SceneClient, words: str) -> bool:
    """``words`` among the scene page's rendered text (innerText leaves hidden text out)."""
    frame = client.page.locator("#scene").element_handle().content_frame()
    return bool(frame.evaluate("(w) => document.body.innerText.includes(w)", words))


def test_a_click_tells_the_tube_and_elevation_and_labels_the_waypoint(
    console: Console, client: SceneClient
) -> None:
    x_mm = float(wall_to_frame_mm(PLANT, "rear", 87, 32_514.0)[0])
    client.click_wall(x_mm, 1014.0)
    words = wait_for(
        "the click's address in the message line",
        lambda: (console.scene_state()["message"] or {}).get("body"),
    )
    # The click lands within a pixel or two of the point: the same tube, EL to a few mm.
    assert words.startswith("rear · tube 87 · EL 32.5"), words
    wait_for("the address shown in the message line", lambda: _visible_text(client, words))
    point = console.scene_state()["draft"]["waypoints"][-1]
    assert describe_point(PLANT, point["x_mm"], point["y_mm"]) == words
    assert point["label"].startswith("tube 87 · EL 32.5")
    # The waypoint list gives tube and elevation beside x/y.
    assert _visible_text(client, "EL (m)")


def test_a_click_on_a_fin_says_between_which_tubes(console: Console, client: SceneClient) -> None:
    between = float(wall_to_frame_mm(PLANT, "rear", 84, 32_300.0, across_mm=38.1)[0])
    client.click_wall(between, 800.0)
    words = wait_for(
        "the fin click's address",
        lambda: (
            (b := (console.scene_state()["message"] or {}).get("body", "")) and "fin" in b and b
        ),
    )
    assert words.startswith("rear · fin between 84 and 85 · EL 32.3"), words
