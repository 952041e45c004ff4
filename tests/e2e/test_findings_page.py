"""The page's findings (issue 14): the operator sets a finding beside the report and sees
its mark on the wall map; a click on the mark lists the place's history. Real console
under uvicorn, real Chromium, without the 3D scene (only the page is looked at)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from tests.e2e.fixtures import own_console
from tests.e2e.harness import (
    OPERATOR_TOKEN,
    Console,
    SceneClient,
    launch_client,
    wait_for,
)

ROOT = Path(__file__).resolve().parents[2]
SCREENSHOT = ROOT / "docs" / "screenshots" / "15_findings_wall_map.png"
KEEP_SCREENSHOTS = os.environ.get("CDPR_SCREENSHOTS") == "1"  # else only tmp_path
MISSION = {
    "name": "rear_wall_tubes_80s",
    "work_order": "WO-2026-0815",
    "waypoints": [
        {"x_mm": 1000, "y_mm": 1000},
        {"x_mm": 1400, "y_mm": 900, "dwell_s": 0.3, "label": "tube 84 pit cluster"},
        {"x_mm": 900, "y_mm": 700, "dwell_s": 0.3, "label": "tube 78 weld"},
    ],
    "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 400},
}


console = own_console("findings", scene=False)


def _finished_run(console: Console) -> str:
    plan = console.api("POST", "/api/v1/plans", {"mission": MISSION})
    console.api("POST", "/api/v1/drive/enable")
    console.api("POST", "/api/v1/drive/home")
    run = console.api("POST", "/api/v1/runs", {"plan_id": plan["plan_id"]})
    run_id: str = run["run_id"]

    def ended() -> bool:
        got = console.api("GET", f"/api/v1/runs/{run_id}")
        return got["state"] == "completed" and not got["stopping"]

    wait_for("the run to complete", ended)
    return run_id


def _history_shown(page: Any) -> bool:
    page.locator(".wall-map .finding-mark[data-severity='repair_next_outage']").click()
    page.wait_for_timeout(500)
    return bool(page.locator("#place-history .trend-card").count())


def test_an_operator_sets_a_finding_and_sees_its_mark_on_the_wall_map(
    console: Console, playwright: Any, tmp_path: Path
) -> None:
    # The last outage: found by an operator over REST, the place's earlier finding.
    earlier = _finished_run(console)
    for waypoint, kind, severity in ((1, "pitting", "monitor"), (2, "weld_defect", "acceptable")):
        console.api("PUT", f"/api/v1/runs/{earlier}/defects/{waypoint}/finding",
                    {"kind": kind, "severity": severity, "note": "first seen"})  # fmt: skip
    run_id = _finished_run(console)
    client = SceneClient(console, launch_client(playwright, tmp_path / "operator"), OPERATOR_TOKEN)
    try:
        page = client.page
        page.locator("#session", has_text="operator").wait_for()
        page.locator(f"#runs tr[data-run-id='{run_id}']").click()
        editor = page.locator("#finding-editor")
        editor.locator("h3", has_text="tube 84 pit cluster").wait_for()
        assert "no image" in editor.inner_text()  # no camera image in this build yet
        previous = editor.locator(".previous")
        assert (
            "pitting · monitor" in previous.inner_text() and "first seen" in previous.inner_text()
        )
        page.locator(".wall-map .finding-mark[data-severity='acceptable']").wait_for()
        editor.locator("select[name=kind]").select_option("pitting")
        editor.locator("select[name=severity]").select_option("repair_now")
        editor.locator("textarea[name=note]").fill("Pits up to 2 mm on the crown, <b>deep</b>")
        editor.locator("input[name=measured_size_mm]").fill("2")
        editor.locator("button[type=submit]").click()
        editor.locator("button[type=submit]", has_text="Save change").wait_for()  # it exists

        stored = console.api("GET", f"/api/v1/runs/{run_id}/defects/1/finding")
        assert (stored["kind"], stored["severity"]) == ("pitting", "repair_now")
        assert stored["updated_by"] == "operator (token 1)"
        assert stored["work_order"] == "WO-2026-0815"

        tube = stored["tube"]
        mark = page.locator(
            f".wall-map .finding-mark[data-severity='repair_now'][data-tube='{tube}']"
        )
        mark.wait_for()
        assert mark.get_attribute("fill") == "#c62828"
        assert page.locator(".legend").inner_text().count("repair") == 2
        mark.click()
        history = page.locator("#place-history .trend-card")
        history.first.wait_for()
        assert history.count() == 2  # the last outage's, then this one's: left to right
        assert (
            "monitor" in history.nth(0).inner_text() and "repair now" in history.nth(1).inner_text()
        )
        assert "<b>deep</b>" in page.locator("#place-history").inner_text()  # text, not markup

        # A change goes with the ETag the page holds: a second save is a change, not a 412.
        editor.locator("select[name=severity]").select_option("repair_next_outage")
        editor.locator("button[type=submit]").click()
        page.locator(".wall-map circle.finding-mark[data-severity='repair_next_outage']").wait_for()
        history = console.api("GET", f"/api/v1/runs/{run_id}/defects/1/finding/history")
        assert len(history["changes"]) == 2

        page.set_viewport_size({"width": 1280, "height": 1750})  # the whole side column
        wait_for("the place's history again (the map was redrawn on save)",
                 lambda: _history_shown(page))  # fmt: skip
        page.locator("aside").screenshot(
            path=str(SCREENSHOT if KEEP_SCREENSHOTS else tmp_path / "aside.png")
        )
    finally:
        client.close()
