"""Saving a mission or robot file keeps the file's mode; a new file gets the umask's."""

from __future__ import annotations

import os
import stat
from pathlib import Path

from cdpr_core import Mission
from tests.conftest import MISSIONS

PAPER = Mission.load(MISSIONS / "paper_example.json")


def mode_of(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def test_a_new_mission_file_gets_the_mode_the_umask_gives(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        PAPER.save(tmp_path / "new.json")
    finally:
        os.umask(old)
    assert mode_of(tmp_path / "new.json") == 0o644  # 0o666 & ~0o022, as open() would give


def test_saving_over_a_mission_file_keeps_its_mode(tmp_path: Path) -> None:
    path = tmp_path / "shared.json"
    for mode in (0o644, 0o640, 0o664):
        path.write_text("{}")
        path.chmod(mode)
        PAPER.save(path)
        assert mode_of(path) == mode, f"saving changed mode {mode:o} to {mode_of(path):o}"
        assert Mission.load(path) == PAPER


def test_the_console_replacing_a_mission_keeps_its_mode(tmp_path: Path) -> None:
    from app.missions.store import MissionStore

    store = MissionStore(tmp_path)
    entry = store.create(PAPER)
    path = tmp_path / f"{PAPER.name}.json"
    path.chmod(0o644)
    renamed = PAPER.model_copy(update={"notes": "second save"})
    store.replace(PAPER.name, renamed, entry.version)
    assert mode_of(path) == 0o644
