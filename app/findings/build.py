"""The findings service from settings: its database, the plant file, the data folder."""

from __future__ import annotations

from typing import Any

from app.findings.place import load_plant
from app.findings.service import FindingService
from app.findings.store import FindingStore
from app.settings import EXAMPLES_DIR, Settings

DATABASE = "findings.sqlite3"


def build_findings(settings: Settings, dispatcher: Any) -> FindingService:
    own = settings.user_missions_dir / "plant.json"  # as the robot file: the operators' first
    plant = load_plant(own if own.is_file() else EXAMPLES_DIR / "plant.json")
    return FindingService(
        FindingStore(settings.data_dir / DATABASE), dispatcher, plant, settings.data_dir
    )
