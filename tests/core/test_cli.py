"""``python -m cdpr_core``: the summary printer for mission files."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from ..conftest import MISSIONS, ROOT


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "cdpr_core", *args], capture_output=True, text=True, cwd=ROOT
    )


def test_prints_the_paper_mission_summary() -> None:
    result = _run(str(MISSIONS / "paper_example.json"))
    assert result.returncode == 0, result.stderr
    assert "duration     38.658 s over 5 segments" in result.stdout


def test_json_output() -> None:
    result = _run(str(MISSIONS / "paper_example.json"), "--json")
    assert json.loads(result.stdout)["n_samples"] == 38659


def test_bad_file_is_an_error_in_words(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"name": "x"}')
    result = _run(str(bad))
    assert result.returncode == 2
    assert "waypoints: Field required" in result.stderr


def test_infeasible_mission_lists_violations(tmp_path: Path) -> None:
    mission = json.loads((MISSIONS / "paper_example.json").read_text())
    mission["profile"]["a_max_mm_s2"] = 100
    path = tmp_path / "fast.json"
    path.write_text(json.dumps(mission))
    result = _run(str(path))
    assert result.returncode == 3
    assert "equal-thirds acceleration" in result.stderr
