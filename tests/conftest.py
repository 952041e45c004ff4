"""Shared fixtures: the default robot, the paper's mission, a console's settings,
hypothesis profiles."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from hypothesis import settings as hypothesis_settings

from app.main import create_app
from app.settings import Settings
from cdpr_core import Mission, RobotConfig
from tests.support.settings import console_settings

ROOT = Path(__file__).resolve().parent.parent
MISSIONS = ROOT / "missions"

# No deadlines: CI machines are slow and shared; speed lives in bench/.
hypothesis_settings.register_profile("default", deadline=None, max_examples=150)
hypothesis_settings.load_profile("default")


@pytest.fixture
def robot() -> RobotConfig:
    return RobotConfig.load(MISSIONS / "robot.json")


@pytest.fixture
def paper_mission() -> Mission:
    return Mission.load(MISSIONS / "paper_example.json")


@pytest.fixture
def settings_overrides() -> dict[str, Any]:
    """What a folder's tests change in ``settings`` (a conftest there overrides this)."""
    return {}


@pytest.fixture
def settings(tmp_path: Path, settings_overrides: dict[str, Any]) -> Settings:
    """A console's settings on temporary folders: simulated clock, no scene, the tokens
    'op-token' (operator) and 'view-token' (viewer) unless the folder says otherwise."""
    return console_settings(tmp_path, **settings_overrides)


@pytest.fixture
def client(settings: Settings) -> Iterator[TestClient]:
    """The app through create_app, with its lifespan running (a folder may override this:
    the scene's tests mean a viser client)."""
    with TestClient(create_app(settings)) as test_client:
        yield test_client
