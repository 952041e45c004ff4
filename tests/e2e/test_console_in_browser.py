"""The console in a real browser: the page, the scene, clicks, plan, dispatch, e-stop.

The scene client's WebSocket lives in a Web Worker, so what the server did is asserted
on the server side (/scene/state and the REST API), as VISER_NOTES advises.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from tests.e2e.harness import (
    VIEWER_TOKEN,
    Console,
    SceneClient,
    acknowledged,
    pixel_std,
    wait_for,
)


def waypoints(console: Console) -> list[dict[str, Any]]:
    return list(console.scene_state()["draft"]["waypoints"])


def test_the_page_loads_and_the_scene_renders(console: Console, operator: SceneClient) -> None:
    client = operator
    assert client.page.locator("#estop").is_visible()
    assert "operator" in client.page.locator("#session").inner_text()
    box = client.canvas_box()
    assert box is not None
    # Below the software-WebGL notice (top left), above the axes gizmo (bottom left).
    shot = client.page.screenshot(
        clip={"x": box["x"] + 300, "y": box["y"] + 150, "width": 400, "height": 400}
    )
    assert pixel_std(shot) > 10.0, "the scene looks blank"


def test_clicks_add_waypoints_drags_move_them_refusals_say_why(
    console: Console, operator: SceneClient
) -> None:
    client = operator
    before = len(waypoints(console))
    client.click_wall(1200.0, 900.0)
    added = wait_for("the waypoint", lambda: waypoints(console)[before:])
    assert math.hypot(added[0]["x_mm"] - 1200.0, added[0]["y_mm"] - 900.0) < 5.0
    client.click_wall(150.0, 150.0)  # a slack cable there
    notice = client.frame.get_by_text("below the 5 N minimum")
    notice.first.wait_for()
    assert len(waypoints(console)) == before + 1
    # Dragging the marker moves its waypoint to where it is released.
    client.drag_wall((1200.0, 900.0), (1000.0, 1050.0))

    def moved() -> dict[str, Any] | None:
        point = waypoints(console)[before]
        return point if point["x_mm"] != added[0]["x_mm"] else None

    point = wait_for("the dragged waypoint", moved)
    assert math.hypot(point["x_mm"] - 1000.0, point["y_mm"] - 1050.0) < 5.0
    assert len(waypoints(console)) == before + 1  # moved, not added
    client.button("Clear all").click()
    wait_for("an empty draft", lambda: not waypoints(console))


def test_plan_dispatch_and_watch_the_run_complete(console: Console, operator: SceneClient) -> None:
    client = operator
    for x_mm, y_mm in ((1200.0, 900.0), (1500.0, 1000.0)):
        n = len(waypoints(console))
        client.click_wall(x_mm, y_mm)
        wait_for("the waypoint", lambda n=n: len(waypoints(console)) > n)
    client.button("Plan preview").click()
    preview = wait_for("the preview", lambda: console.scene_state()["preview"])
    assert preview["feasible"] and preview["dispatchable"]
    client.tab("Run")
    client.button("Enable").click()
    wait_for(
        "the drive enabled",
        lambda: console.api("GET", "/api/v1/drive")["state"] == "operation_enabled",
    )
    client.button("Home").click()
    wait_for("the drive homed", lambda: console.api("GET", "/api/v1/drive")["homed"])
    client.button("Dispatch previewed plan").click()
    run = wait_for(
        "the run to end",
        lambda: next(
            (
                r
                for r in console.api("GET", "/api/v1/runs")["runs"]
                if r["plan_id"] == preview["plan_id"]
                and r["state"] not in ("queued", "running", "paused")
            ),
            None,
        ),  # fmt: skip
    )
    assert run["state"] == "completed", run
    assert run["plan_id"] == preview["plan_id"]  # exactly the previewed plan
    client.frame.get_by_text("Run completed").first.wait_for()
    report = console.api("GET", f"/api/v1/runs/{run['run_id']}/report")
    assert report["n_captured"] == 2
    client.tab("Plan")
    client.button("Clear all").click()
    wait_for("an empty draft", lambda: not waypoints(console))


def test_a_drive_fault_is_told_in_words_in_the_scene(
    console: Console, operator: SceneClient
) -> None:
    client = operator
    for x_mm, y_mm in ((1100.0, 800.0), (1400.0, 900.0)):
        n = len(waypoints(console))
        client.click_wall(x_mm, y_mm)
        wait_for("the waypoint", lambda n=n: len(waypoints(console)) > n)
    client.button("Plan preview").click()
    wait_for("the preview", lambda: (console.scene_state()["preview"] or {}).get("dispatchable"))
    console.api("POST", "/api/v1/drive/enable")
    console.api("POST", "/api/v1/drive/home")
    console.api("POST", "/api/v1/drive/sim/faults", {"kind": "following_error"})  # L3 jams
    client.tab("Run")
    client.button("Dispatch previewed plan").click()

    # Notifications close by themselves: what was told is checked on the server side,
    # what stays on screen (the fault in the Run tab) in the page.
    def told(title: str) -> list[dict[str, str]]:
        notes = console.scene_state()["told_everyone"]
        return [n for n in notes if n["title"] == title]

    (fault,) = wait_for("the fault to be told", lambda: told("Drive fault"))[-1:]
    assert "L3 following error" in fault["body"]  # the words of the drive's fault
    assert wait_for("the run's end to be told", lambda: told("Run faulted"))
    client.frame.get_by_text("Fault:").first.wait_for()
    client.button("Fault reset").click()
    wait_for("the fault reset", lambda: not console.api("GET", "/api/v1/drive")["fault"])
    client.tab("Plan")
    client.button("Clear all").click()
    wait_for("an empty draft", lambda: not waypoints(console))


def test_two_operators_see_the_same_draft(
    console: Console, operator: SceneClient, open_client: Callable[..., SceneClient]
) -> None:
    first = operator
    second = open_client()
    second.wait_ready(known_ids={first.client_id} if first.client_id is not None else set())
    second.click_wall(1000.0, 700.0)
    wait_for("the waypoint", lambda: waypoints(console))
    # The first operator's panel lists the waypoint the second one added.
    first.frame.get_by_text("1 waypoint").first.wait_for()
    assert len(console.scene_state()["clients"]) >= 2
    first.button("Clear all").click()
    second.frame.get_by_text("0 waypoints").first.wait_for()


def test_the_emergency_stop_stops_the_drive_from_any_signed_in_page(
    console: Console, open_client: Callable[..., SceneClient]
) -> None:
    if console.api("GET", "/api/v1/drive")["fault"]:
        console.api("POST", "/api/v1/drive/reset")
    console.api("POST", "/api/v1/drive/enable")
    assert console.api("GET", "/api/v1/drive")["state"] == "operation_enabled"
    viewer = open_client(VIEWER_TOKEN)  # the page's stop works for viewers too
    viewer.page.locator("#session").get_by_text("viewer").wait_for()
    viewer.page.click("#estop")
    viewer.page.locator("#latch", has_text="EMERGENCY STOP LATCHED").wait_for()
    stopped = wait_for(
        "the drive to stop",
        lambda: (
            console.api("GET", "/api/v1/drive")["state"]
            in ("switch_on_disabled", "quick_stop_active")
        ),
    )
    assert stopped
    # Acknowledging needs the operator: the viewer's button says so; the next tests need
    # the latch gone, so it is acknowledged over REST once the platform is at rest.
    assert viewer.page.locator("#acknowledge").is_disabled()
    wait_for("the latch acknowledged", lambda: acknowledged(console))
