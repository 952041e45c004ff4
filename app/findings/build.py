"""The findings service from settings: its database, the plant, the data folder."""

from __future__ import annotations

from typing import Any

from app.findings.service import FindingService
from app.findings.store import FindingStore
from app.settings import Settings
from cdpr_core import Plant

DATABASE = "findings.sqlite3"


def build_findings(settings: Settings, dispatcher: Any, plant: Plant | None) -> FindingService:
    """``plant``: the console's plant (its name heads the reports), None without one."""
    return FindingService(
        FindingStore(settings.data_dir / DATABASE), dispatcher, plant, settings.data_dir
    )
