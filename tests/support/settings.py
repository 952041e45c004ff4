"""Settings of a console under test: temporary folders, known tokens, simulated clock.

``console_settings`` is the one builder; the ``settings`` fixture (``tests/conftest.py``)
calls it with a folder's ``settings_overrides`` (the scene's tests switch the scene on,
the findings' tests name their tokens).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from app.settings import Settings
from tests.support.console_process import ConsoleFolders

OPERATOR_TOKEN = "op-token"
VIEWER_TOKEN = "view-token"
TOKENS = {OPERATOR_TOKEN: "operator", VIEWER_TOKEN: "viewer"}


def console_settings(root: Path, **overrides: Any) -> Settings:
    """Settings on ``root``/data and ``root``/missions (with the robot file and the paper's
    example); ``overrides`` replace any setting."""
    folders = ConsoleFolders.create(root)
    values: dict[str, Any] = {
        "data_dir": folders.data,
        "missions_dir": folders.missions,
        "api_tokens": TOKENS,
        "clock": "simulated",
        # In-process tests run the drive's cycle in the console's own thread; the consoles
        # started as processes (tests/support/console_process.py) run the link process.
        "drive_link": "thread",
        "enable_scene": False,
        "viser_port": 0,
    }
    return Settings(**{**values, **overrides})
