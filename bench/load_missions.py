"""Plan every mission bench/load.py can send, on the robot its console runs, and list the refused.

Run: ``.venv/bin/python bench/load_missions.py`` (about half a minute; exit 1 when any is
refused).

The load's clients send each stored mission and the paper's mission in VARIANTS versions,
each with its own first dwell (``variant_dwell_s``), and the driver plans the paper's mission
as stored. A version the console refuses is a 422 in the load's figures that says nothing of
the console under load: one such, a first dwell of 1..4 ms under the camera's 5 ms exposure,
was the "1 x 422 POST /plans" of docs/load.md. Each is planned here as the console plans it
(``plan_mission`` on ``missions/robot.json``, no plant station), so a change to the robot file,
the planner's rules or the bench's missions shows up here first, with the field and reason.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from bench.load import POOL, VARIANTS, paper_version, pool_mission  # noqa: E402
from cdpr_core import Mission, PlanningError, RobotConfig, plan_mission  # noqa: E402
from cdpr_core.errors import InputError  # noqa: E402


def sent_missions(paper: dict[str, Any]) -> Iterator[tuple[str, dict[str, Any]]]:
    """(what sends it, the mission) for every mission the load sends to be planned; POST
    /missions saves pool_mission(i, 0 or 1) under new names, already among these."""
    yield "driver: paper_example as stored", paper
    for version in range(VARIANTS):
        yield f"client: paper_example inline, version {version}", paper_version(paper, version)
    for i in range(POOL):
        for variant in range(VARIANTS):
            yield f"client: load-{i}, variant {variant}", pool_mission(i, variant)


def refusal(mission: dict[str, Any], robot: RobotConfig) -> str | None:
    """Why the console would refuse ``mission`` (422), or None when it plans."""
    try:
        plan_mission(Mission.model_validate(mission), robot)
    except (InputError, PlanningError) as exc:
        return str(exc)
    return None


def main() -> int:
    robot = RobotConfig.load(ROOT / "missions" / "robot.json")
    paper = json.loads((ROOT / "missions" / "paper_example.json").read_text())
    start_s = time.perf_counter()
    planned, refused = 0, 0
    for sender, mission in sent_missions(paper):
        planned += 1
        reason = refusal(mission, robot)
        if reason is not None:
            refused += 1
            print(f"REFUSED {sender}: {reason}")
    took_s = time.perf_counter() - start_s
    print(f"{planned} missions planned in {took_s:.1f} s, {refused} refused")
    return 1 if refused else 0


if __name__ == "__main__":
    sys.exit(main())
