"""The feasible area shaded by the lowest natural frequency of the sway, in a real browser:
the "Shade by" choice redraws the map and its legend, and back again."""

from __future__ import annotations

import io
import time

import numpy as np
import pytest

from tests.e2e.fixtures import own_console, scene_client_on
from tests.e2e.harness import SceneClient

PNG = pytest.importorskip("PIL.Image")
# A console of its own: the shading is the scene's shared state, others' clicks aside.
shading_console = own_console("shading")
client = scene_client_on("shading_console")


def _shot(client: SceneClient) -> np.ndarray:
    shot = client.frame.locator("canvas").first.screenshot()
    return np.asarray(PNG.open(io.BytesIO(shot)).convert("RGB"), dtype=np.int16)


def _canvas(client: SceneClient) -> np.ndarray:
    """The canvas once the software renderer has drawn what it was sent: two shots half a
    second apart that agree (a loaded machine draws a new image several frames later)."""
    previous = _shot(client)
    deadline = time.monotonic() + 20.0
    while True:
        time.sleep(0.5)
        current = _shot(client)
        if (np.abs(current - previous).sum(axis=2) > 30).mean() < 0.002:
            return current
        if time.monotonic() > deadline:
            raise TimeoutError("the scene's canvas kept changing for 20 s")
        previous = current


def _changed(a: np.ndarray, b: np.ndarray, block: int = 32) -> float:
    """The fraction of 32 x 32 px blocks whose mean colour differs: the map's colours, not
    the whole picture's one-pixel shift between two renders (seen here: every stripe's and
    label's edge then differs, 15 % of the pixels, but a block's mean by a few levels)."""
    h, w = (
        (min(a.shape[0], b.shape[0]) // block) * block,
        (min(a.shape[1], b.shape[1]) // block) * block,
    )

    def means(image: np.ndarray) -> np.ndarray:
        return image[:h, :w].reshape(h // block, block, w // block, block, 3).mean(axis=(1, 3))

    return float((np.abs(means(a) - means(b)).sum(axis=2) > 30).mean())


def _choose(client: SceneClient, option: str) -> None:
    client.frame.get_by_label("Shade by", exact=True).click()
    client.frame.get_by_role("option", name=option).first.click()


def test_the_map_shades_by_the_lowest_mode_and_back(client: SceneClient) -> None:
    client.dismiss_notices()  # the renderer's notice fades out over the canvas otherwise
    client.frame.get_by_text("tension margin of T2, T3").first.wait_for()
    margin = _canvas(client)
    _choose(client, "lowest mode")
    client.frame.get_by_text("lowest natural frequency of the platform").first.wait_for()
    legend = client.frame.get_by_text(" Hz").first.inner_text()
    assert "Hz" in legend
    mode = _canvas(client)
    assert _changed(mode, margin) > 0.05  # the wall's colours, not a pixel or two
    _choose(client, "tension margin")
    client.frame.get_by_text("tension margin of T2, T3").first.wait_for()
    back = _canvas(client)
    assert _changed(back, margin) < 0.01
