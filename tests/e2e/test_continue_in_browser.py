"""The page offers "Continue: N of M defects left" under a stopped run's report, and its
press continues the run (issue 15). Its own console, simulated clock; only the page."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tests.e2e.fixtures import own_console
from tests.e2e.harness import (
    VIEWER_TOKEN,
    ApiError,
    Console,
    SceneClient,
    launch_client,
    wait_for,
)

MISSION = {
    "name": "west_wall_row_4",
    "waypoints": [{"x_mm": 1000.0, "y_mm": 1000.0}]
    + [
        {"x_mm": x, "y_mm": y, "dwell_s": 8.0, "label": f"tube {k}"}
        for k, (x, y) in enumerate([(700, 800), (1300, 800), (700, 1100), (1300, 1100)], 1)
    ],
    "profile": {"kind": "trapezoid", "v_max_mm_s": 200.0, "a_max_mm_s2": 300.0},
}


own = own_console("continue")


def _ready(console: Console) -> None:
    def reset() -> bool:
        try:
            console.api("POST", "/api/v1/drive/reset")
        except ApiError as exc:  # still in the fault reaction, or coming to rest
            if exc.status != 409:
                raise
            return False
        return True

    wait_for("the fault reset", reset)
    console.api("POST", "/api/v1/drive/enable")
    console.api("POST", "/api/v1/drive/home")


def _faulted_mid_way(console: Console) -> str:
    """A run faulted after its first capture; tried again if a loaded machine let the run
    end before the fault came (the simulated clock runs as fast as it can)."""
    for _ in range(3):
        console.api("POST", "/api/v1/drive/enable")
        console.api("POST", "/api/v1/drive/home")
        plan = console.api("POST", "/api/v1/plans", {"mission": MISSION})
        run_id: str = console.api("POST", "/api/v1/runs", {"plan_id": plan["plan_id"]})["run_id"]

        def captured(run_id: str = run_id) -> bool:
            # The picture, not the arrival's event: the shutter opens once the platform is
            # still (its row has settle_s then), a fault before it leaves no picture.
            captures = console.api("GET", f"/api/v1/runs/{run_id}/captures")["captures"]
            return any(c["settle_s"] is not None for c in captures)

        wait_for("the first picture", captured)
        console.api("POST", "/api/v1/drive/sim/faults", {"kind": "slack_cable"})

        def ended(run_id: str = run_id) -> str | None:
            run = console.api("GET", f"/api/v1/runs/{run_id}")
            return None if run["state"] in ("queued", "running", "paused") else run["state"]

        state = wait_for("the run to end", ended)
        _ready(console)
        if state == "faulted":
            return run_id
    raise AssertionError("three runs ended before their fault")


def test_the_report_offers_continue_and_the_press_continues_the_run(
    own: Console, playwright: Any, tmp_path: Path
) -> None:
    old = _faulted_mid_way(own)
    offer = own.api("GET", f"/api/v1/runs/{old}/report")["continuation"]
    assert offer["possible"] and 0 < offer["n_left"] < 4
    client = SceneClient(own, launch_client(playwright, tmp_path / "operator"))
    try:
        page = client.page
        page.locator("#session", has_text="operator").wait_for()
        page.locator(f"#runs tr[data-run-id='{old}']").click()
        button = page.locator("#report button.continue-run")
        button.wait_for()
        assert button.inner_text() == f"Continue: {offer['n_left']} of 4 defects left"
        button.click()
        page.locator("#message", has_text=f"Continuing run {old[:8]}").wait_for()
        new = wait_for(
            "the continuation",
            lambda: own.api("GET", f"/api/v1/runs/{old}")["continued_by"],
        )
        wait_for(
            "the continuation to complete",
            lambda: own.api("GET", f"/api/v1/runs/{new}")["state"] == "completed",
        )
        page.locator(f"#runs tr[data-run-id='{old}']").click()
        page.locator("#report .continue-offer", has_text=f"Continued by run {new[:8]}").wait_for()
        assert page.locator("#report button.continue-run").count() == 0
    finally:
        client.close()


def test_a_long_fastest_order_shows_its_progress_on_the_page(
    own: Console, playwright: Any, tmp_path: Path
) -> None:
    import threading

    from bench.bench_routing import defect_sets

    points = defect_sets(200)[0]  # at the limit: seconds of ordering
    mission = {
        "name": "whole_wall",
        "waypoints": [{"x_mm": float(x), "y_mm": float(y)} for x, y in points],
        "profile": {"kind": "trapezoid", "v_max_mm_s": 200.0, "a_max_mm_s2": 200.0},
    }
    # A viewer's page: no scene, whose start in a software renderer shares the page's
    # thread and can hold its timers for seconds.
    client = SceneClient(own, launch_client(playwright, tmp_path / "viewer"), VIEWER_TOKEN)
    try:
        page = client.page
        page.locator("#session", has_text="viewer").wait_for()
        answer: list[Any] = []
        request = threading.Thread(
            target=lambda: answer.append(
                own.api("POST", "/api/v1/plans", {"mission": mission, "order": "fastest"})
            )
        )
        request.start()
        page.locator("#message", has_text="Ordering 200 defects of 'whole_wall'").wait_for()
        request.join(timeout=120)
        assert answer and answer[0]["time_saved_s"] > 0
        page.locator("#message", has_text="Ordering").wait_for(state="detached", timeout=20_000)
    finally:
        client.close()
