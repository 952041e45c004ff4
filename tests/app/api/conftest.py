"""An app on temporary folders, through create_app, with the lifespan running."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import Settings

ROOT = Path(__file__).resolve().parents[3]
OPERATOR = {"Authorization": "Bearer op-token"}
VIEWER = {"Authorization": "Bearer view-token"}


@pytest.fixture
def settings(tmp_path: Path) -> Settings:
    missions = tmp_path / "missions"
    missions.mkdir()
    shutil.copy(ROOT / "missions" / "robot.json", missions / "robot.json")
    shutil.copy(ROOT / "missions" / "paper_example.json", missions / "paper_example.json")
    return Settings(
        data_dir=tmp_path / "data",
        missions_dir=missions,
        api_tokens={"op-token": "operator", "view-token": "viewer"},
        clock="simulated",
        enable_scene=False,
        viser_port=0,
    )


@pytest.fixture
def client(settings: Settings) -> Iterator[TestClient]:
    with TestClient(create_app(settings)) as test_client:
        yield test_client
