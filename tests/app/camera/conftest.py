"""Camera fixtures: the plant, the default camera, scenes with and without defects."""

from __future__ import annotations

import pytest

from app.camera import WallDefects, WallScene
from cdpr_core import CameraSpec, Plant, RobotConfig

from ...conftest import MISSIONS


@pytest.fixture(scope="session")
def plant() -> Plant:
    return Plant.load(MISSIONS / "plant.json")


@pytest.fixture(scope="session")
def camera() -> CameraSpec:
    return RobotConfig.load(MISSIONS / "robot.json").camera


@pytest.fixture(scope="session")
def bare_scene(plant: Plant) -> WallScene:
    """The station's wall with its texture and no welds, no defects."""
    return WallScene.from_truth(plant, WallDefects(seed=3))


@pytest.fixture(scope="session")
def demo_scene(plant: Plant) -> WallScene:
    return WallScene.load(plant, MISSIONS / "wall_defects.json")
