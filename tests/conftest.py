"""Shared fixtures: the default robot, the paper's mission, hypothesis profiles."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import settings

from cdpr_core import Mission, RobotConfig

ROOT = Path(__file__).resolve().parent.parent
MISSIONS = ROOT / "missions"

# No deadlines: CI machines are slow and shared; speed lives in bench/.
settings.register_profile("default", deadline=None, max_examples=150)
settings.load_profile("default")


@pytest.fixture
def robot() -> RobotConfig:
    return RobotConfig.load(MISSIONS / "robot.json")


@pytest.fixture
def paper_mission() -> Mission:
    return Mission.load(MISSIONS / "paper_example.json")
