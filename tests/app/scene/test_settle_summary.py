"""The scene's plan summary says how long the platform settles and when the last sharp
picture is taken (the plan's settle prediction)."""

from __future__ import annotations

from pathlib import Path

from app.scene.summary import plan_summary_md
from cdpr_core import Mission, ProfileSpec, RobotConfig, Waypoint, plan_mission

ROOT = Path(__file__).resolve().parents[3]


def test_the_summary_names_the_longest_settle_and_a_dwell_too_short_for_it() -> None:
    robot = RobotConfig.load(ROOT / "missions" / "robot_compliant.json")
    mission = Mission(
        name="top centre",
        waypoints=[
            Waypoint(x_mm=1500, y_mm=1000),
            Waypoint(x_mm=1500, y_mm=1500, dwell_s=1.0, label="weld"),
        ],
        profile=ProfileSpec(kind="trapezoid", v_max_mm_s=200, a_max_mm_s2=400),
    )
    plan = plan_mission(mission, robot)
    settle_s = float(plan.settle.settle_s[0])
    text = plan_summary_md(plan)
    assert f"| settle before a sharp picture | {settle_s:.2f} s at most (weld" in text
    assert "lowest mode 4.1 Hz" in text
    last = plan.settle.time_to_last_sharp_s
    assert last is not None and f"| last sharp picture | {last:.2f} s" in text
    assert "of dwell too short to settle" in text


def test_a_plan_without_dwells_has_no_settle_rows() -> None:
    robot = RobotConfig.load(ROOT / "missions" / "robot.json")
    plan = plan_mission(Mission.load(ROOT / "missions" / "paper_example.json"), robot)
    assert "settle" not in plan_summary_md(plan)
