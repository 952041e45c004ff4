"""Fixture factories for the browser tests: a module's own console, and an operator's
browser on it with the scene loaded. A module names its fixtures by assigning them:

    live_console = own_console("ux", clock="realtime")
    scene_client = scene_client_on("live_console")
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from tests.e2e.harness import Console, SceneClient, ensure_chromium, launch_client, running_console


def own_console(folder: str, clock: str = "simulated", *, scene: bool = True) -> Any:
    """A console for one module's tests (module scope), in a temporary folder ``folder``;
    ``clock="realtime"`` for runs long enough to watch, ``scene=False`` for the page alone."""

    @pytest.fixture(scope="module")
    def console(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Console]:
        ensure_chromium()
        with running_console(tmp_path_factory.mktemp(folder), clock, scene=scene) as running:
            yield running

    return console


def scene_client_on(console_fixture: str) -> Any:
    """An operator's browser on the console of the fixture named ``console_fixture``,
    signed in with the scene loaded (module scope: loading it in a software renderer is
    the slow part)."""

    @pytest.fixture(scope="module")
    def client(
        request: pytest.FixtureRequest, playwright: Any, tmp_path_factory: pytest.TempPathFactory
    ) -> Iterator[SceneClient]:
        console = request.getfixturevalue(console_fixture)
        scene = SceneClient(console, launch_client(playwright, tmp_path_factory.mktemp("op")))
        scene.wait_ready()
        yield scene
        scene.close()

    return client
