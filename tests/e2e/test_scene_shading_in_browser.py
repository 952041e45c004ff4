"""The feasible area shaded by the lowest natural frequency of the sway, in a real browser:
the "Shade by" choice redraws the map and its legend, and back again."""

from __future__ import annotations

import io
import time
from pathlib import Path

import numpy as np
import pytest

from tests.e2e.harness import SceneClient, ensure_chromium, launch_client, running_console

PNG = pytest.importorskip("PIL.Image")


def _canvas(client: SceneClient) -> np.ndarray:
    time.sleep(1.0)  # the software renderer draws the new image a frame or two later
    shot = client.frame.locator("canvas").first.screenshot()
    return np.asarray(PNG.open(io.BytesIO(shot)).convert("RGB"), dtype=np.int16)


def _choose(client: SceneClient, option: str) -> None:
    client.frame.get_by_label("Shade by", exact=True).click()
    client.frame.get_by_role("option", name=option).first.click()


def test_the_map_shades_by_the_lowest_mode_and_back(tmp_path: Path) -> None:
    ensure_chromium()
    from playwright.sync_api import sync_playwright

    with running_console(tmp_path) as console, sync_playwright() as playwright:
        client = SceneClient(console, launch_client(playwright, tmp_path / "profile"))
        try:
            client.wait_ready()
            client.frame.get_by_text("tension margin of T2, T3").first.wait_for()
            margin = _canvas(client)
            _choose(client, "lowest mode")
            client.frame.get_by_text("lowest natural frequency of the platform").first.wait_for()
            legend = client.frame.get_by_text(" Hz").first.inner_text()
            assert "Hz" in legend
            mode = _canvas(client)
            changed = np.abs(mode - margin).sum(axis=2) > 30
            assert changed.mean() > 0.05  # the wall's colours, not a pixel or two
            _choose(client, "tension margin")
            client.frame.get_by_text("tension margin of T2, T3").first.wait_for()
            back = _canvas(client)
            assert (np.abs(back - margin).sum(axis=2) > 30).mean() < 0.01
        finally:
            client.close()
