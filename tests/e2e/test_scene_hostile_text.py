"""In a real browser: a waypoint label written as HTML shows as text and hides nothing
(issue 19: ``<style>button{visibility:hidden!important}</style>`` as a label hid the
EMERGENCY STOP). Draft names cannot hold such text (they are file names); mission names of
plans and runs, reasons and messages are covered place by place in
tests/app/scene/test_scene_text.py."""

from __future__ import annotations

import re

from tests.e2e.harness import Console, SceneClient, wait_for

HIDE_BUTTONS = "<style>button{visibility:hidden!important}</style>"
IMAGE = "<img src=x onerror=alert(1)>"


def test_a_label_written_as_html_shows_as_text_and_hides_no_button(
    console: Console, operator: SceneClient
) -> None:
    client = operator
    client.click_wall(1100.0, 900.0)
    wait_for("the waypoint", lambda: console.scene_state()["draft"]["waypoints"])
    for label in (IMAGE, HIDE_BUTTONS):
        # viser's <label for> names no element, so: the input in the label's own row
        name = client.frame.locator("label", has_text=re.compile("^Label$"))
        field = name.locator("xpath=ancestor::div[2]").locator("input")
        field.fill(label)
        field.press("Enter")

        def labelled(label: str = label) -> bool:
            return bool(console.scene_state()["draft"]["waypoints"][0]["label"] == label)

        wait_for("the new label", labelled)
        # The waypoint table shows it, as the characters typed.
        client.frame.get_by_role("cell", name=label).first.wait_for()
    assert client.frame.locator("img[src=x]").count() == 0
    assert client.frame.locator("style", has_text="visibility:hidden").count() == 0
    for button in ("EMERGENCY STOP", "Plan preview", "Clear all"):
        assert client.button(button).first.is_visible(), f"the {button} button is hidden"
    client.button("Clear all").click()
    wait_for("an empty draft", lambda: not console.scene_state()["draft"]["waypoints"])
