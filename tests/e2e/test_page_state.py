"""The operator page follows the server's state (issue 18, the page's items): the emergency
stop's latch until it is acknowledged, the drive in words, one progress figure, runs
named alike, a readable report, and no "no runs" when signed out.

Its own console on the real-time clock, so that a run can be watched while it moves;
the tests only look at the page, so the scene is never waited for.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pytest

from tests.e2e.fixtures import own_console
from tests.e2e.harness import (
    VIEWER_TOKEN,
    Console,
    SceneClient,
    acknowledged,
    launch_client,
    wait_for,
)

MISSION = {
    "name": "east_wall_row_2",
    "waypoints": [
        # Away from home (1000, 1000): the run drives an approach leg first.
        {"x_mm": 300.0, "y_mm": 1250.0, "dwell_s": 1.0,
         "label": "tube 5 weld at the north-east header, second row"},
        {"x_mm": 1500.0, "y_mm": 1150.0, "dwell_s": 1.0, "label": "tube 19 bulge"},
        {"x_mm": 1300.0, "y_mm": 600.0, "dwell_s": 1.0, "label": "tube 17 pit"},
        {"x_mm": 600.0, "y_mm": 500.0, "dwell_s": 1.0, "label": "tube 8 crack"},
    ],
    "profile": {"kind": "trapezoid", "v_max_mm_s": 150.0, "a_max_mm_s2": 200.0},
}  # fmt: skip


live = own_console("live", clock="realtime")


@pytest.fixture
def page_of(live: Console, playwright: Any, tmp_path: Path) -> Iterator[SceneClient]:
    client = SceneClient(live, launch_client(playwright, tmp_path / "operator"))
    client.page.locator("#session", has_text="operator").wait_for()
    yield client
    client.close()


@pytest.fixture
def viewer_page(live: Console, playwright: Any, tmp_path: Path) -> Iterator[SceneClient]:
    """A viewer's page: no scene, whose start in a software renderer shares the page's
    thread (same origin) and can hold its timers for seconds, longer than the approach."""
    client = SceneClient(live, launch_client(playwright, tmp_path / "viewer"), VIEWER_TOKEN)
    client.page.locator("#session", has_text="viewer").wait_for()
    yield client
    client.close()


def drive(console: Console) -> dict[str, Any]:
    state: dict[str, Any] = console.api("GET", "/api/v1/drive")
    return state


def boxes(page: Any) -> list[dict[str, float]]:
    return [page.locator(sel).bounding_box() for sel in ("#scene", "#estop")]


def test_the_latch_shows_until_acknowledged_and_nothing_moves(
    live: Console, page_of: SceneClient
) -> None:
    page = page_of.page
    wait_for("no latch left over", lambda: acknowledged(live))
    live.api("POST", "/api/v1/drive/enable")
    # The drive in words as GET /drive says it; the CiA 402 name only in the tooltip.
    status = drive(live)["status"]
    pill = page.locator("#drive-state", has_text=status["label"])
    pill.wait_for()
    assert pill.get_attribute("title") == f"CiA 402 state: {status['cia402']}"
    assert "operation_enabled" not in page.locator("header").inner_text()
    page.locator("#next-step", has_text=status["next_step"]).wait_for()
    before = boxes(page)

    page.click("#estop")
    latch = page.locator("#latch", has_text="EMERGENCY STOP LATCHED")
    latch.wait_for()
    assert drive(live)["estop_latched_at"] is not None
    assert boxes(page) == before, "the latch moved the scene or the buttons"
    page.locator("#drive-state", has_text="Emergency stop latched").wait_for()
    page.locator("#next-step", has_text="Acknowledge").wait_for()
    page.reload()  # the latch is the server's: a reload still shows it
    latch.wait_for()
    assert boxes(page) == before

    # Acknowledged on the page once the platform is at rest, then enabled over REST.
    wait_for("the platform at rest", lambda: drive(live)["state"] != "quick_stop_active")
    page.click("#acknowledge")
    latch.wait_for(state="hidden")
    assert drive(live)["estop_latched_at"] is None
    live.api("POST", "/api/v1/drive/enable")
    page.locator("#drive-state", has_text=drive(live)["status"]["label"]).wait_for()
    text = page.locator("body").inner_text()
    assert "LATCHED" not in text and "quick_stop_active" not in text, text
    assert "Emergency stop" not in page.locator("#statusbar").inner_text()
    assert boxes(page) == before

    # A latch pressed elsewhere (over REST) shows without a reload, and goes when it is
    # acknowledged elsewhere.
    live.api("POST", "/api/v1/estop")
    latch.wait_for()
    wait_for("the latch acknowledged over REST", lambda: acknowledged(live))
    latch.wait_for(state="hidden")
    assert boxes(page) == before


def test_one_progress_figure_runs_named_alike_and_a_readable_report(
    live: Console, viewer_page: SceneClient
) -> None:
    page = viewer_page.page
    wait_for("no latch left over", lambda: acknowledged(live))
    live.api("POST", "/api/v1/missions", MISSION)
    plan = live.api("POST", "/api/v1/plans", {"mission_name": MISSION["name"]})
    live.api("POST", "/api/v1/drive/enable")
    live.api("POST", "/api/v1/drive/home")
    run = live.api("POST", "/api/v1/runs", {"plan_id": plan["plan_id"], "move_to_start": True})
    run_id = run["run_id"]
    # Live from the telemetry socket (the polls are the fallback): it is open.
    wait_for("the page's telemetry socket", lambda: page.evaluate("state.socket?.readyState") == 1)
    row = page.locator(f"#runs tr[data-run-id='{run_id}']")
    progress = row.locator("td.progress")
    # The approach leg (home to the mission's start) is named while it runs.
    progress.filter(has_text="approach").wait_for()

    # Live: the page's figure follows REST's during the mission, paused mid-way to read it.
    wait_for("the mission under way", lambda: live.api("GET", f"/api/v1/runs/{run_id}")[
        "progress"] > 0.2, timeout_s=90)  # fmt: skip
    live.api("POST", f"/api/v1/runs/{run_id}/pause")

    def same_figure() -> float | None:
        rest = live.api("GET", f"/api/v1/runs/{run_id}")
        shown = float(progress.get_attribute("data-progress") or "nan")
        return rest["progress"] if rest["state"] == "paused" and shown == rest["progress"] else None

    figure = wait_for("the page's progress to be REST's", same_figure)
    assert 0 < figure < 1
    assert progress.inner_text() == f"{int(100 * figure)} %"

    # Named the same way in the list and in the report (and in the scene): UTC date, time,
    # mission, short id.
    created = datetime.fromisoformat(run["created_at"])
    label = f"{created.astimezone(UTC):%Y-%m-%d %H:%M:%S} UTC · {MISSION['name']} · {run_id[:8]}"
    assert row.locator("td.run-label").inner_text() == label
    row.click()
    page.locator("#report .report-run", has_text=label).wait_for()
    # Ended, the report is built once more and then holds still to be measured.
    live.api("POST", f"/api/v1/runs/{run_id}/abort")
    page.locator("#report .report-run", has_text=f"{label}: aborted").wait_for()

    # The report's table: a capture time, and a long label on one line, whole in its title.
    first = page.locator("#report tbody tr").first
    first.locator("td.time", has_text=re.compile(r"^\d\d:\d\d:\d\d$")).wait_for()
    cell = first.locator("td.label")
    assert cell.get_attribute("title") == MISSION["waypoints"][0]["label"]
    line_px = float(cell.evaluate("td => getComputedStyle(td).lineHeight").removesuffix("px"))
    assert cell.bounding_box()["height"] < 2 * line_px, "the label wraps"
    assert cell.evaluate("td => td.scrollWidth > td.clientWidth"), "this label should be cut"


def test_signed_out_the_page_says_sign_in_to_see_runs(
    live: Console, playwright: Any, tmp_path: Path
) -> None:
    if not live.api("GET", "/api/v1/runs")["runs"]:
        live.api("POST", "/api/v1/missions", MISSION)
        plan = live.api("POST", "/api/v1/plans", {"mission_name": MISSION["name"]})
        wait_for("no latch left over", lambda: acknowledged(live))
        live.api("POST", "/api/v1/drive/enable")
        live.api("POST", "/api/v1/drive/home")
        live.api("POST", "/api/v1/runs", {"plan_id": plan["plan_id"]})
    context = launch_client(playwright, tmp_path / "nobody")
    try:
        page = context.pages[0] if context.pages else context.new_page()
        page.goto(live.base_url + "/")
        page.locator("#login").wait_for()
        page.locator("#runs tbody", has_text="sign in to see runs").wait_for()
        assert "no runs" not in page.locator("#runs").inner_text()
    finally:
        context.close()
