"""The console under test, started once, and Playwright with Debian's Chromium."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.e2e.fixtures import scene_client_on
from tests.e2e.harness import Console, SceneClient, ensure_chromium, launch_client, running_console


@pytest.fixture(scope="session")
def console(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Console]:
    ensure_chromium()
    with running_console(tmp_path_factory.mktemp("console")) as running:
        yield running


@pytest.fixture(scope="session")
def playwright() -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as driver:
        yield driver


# One operator's browser on the session's console, signed in with the scene loaded,
# shared by a module's tests.
operator = scene_client_on("console")


@pytest.fixture
def open_client(
    console: Console, playwright: Any, tmp_path: Path
) -> Iterator[Callable[..., SceneClient]]:
    """Open the page in another browser context (one per client) and sign in."""
    opened: list[SceneClient] = []

    def open_one(token: str | None = None) -> SceneClient:
        context = launch_client(playwright, tmp_path / f"profile{len(opened)}")
        client = SceneClient(console, context, *([token] if token else []))
        opened.append(client)
        return client

    yield open_one
    for client in opened:
        client.close()
