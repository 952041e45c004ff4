"""Print a plan's summary for a mission file:
``python -m cdpr_core MISSION [--robot FILE] [--plant FILE]``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from cdpr_core.errors import CdprError, PlanningError
from cdpr_core.mission import Mission
from cdpr_core.planner import Plan, plan_mission
from cdpr_core.plant import Plant
from cdpr_core.robot import RobotConfig
from cdpr_core.settle_options import SettleOption, compare_settle

DEFAULT_ROBOT = Path("missions/robot.json")
DEFAULT_PLANT = Path("missions/plant.json")
_LIMITS = (
    ("v_max_mm_s", "v_max", "mm/s"),
    ("a_max_mm_s2", "a_max", "mm/s^2"),
    ("j_max_mm_s3", "j_max", "mm/s^3"),
)


def _profile_words(profile: dict[str, Any]) -> str:
    """The kind and the limits that are set, e.g. 'trapezoid, v_max 200 mm/s, a_max 400 mm/s^2'."""
    parts = [profile["kind"]]
    parts += [f"{name} {profile[key]:g} {unit}" for key, name, unit in _LIMITS if profile.get(key)]
    if profile["kind"] == "time_optimal":
        parts.append("cable and tension limits from the robot")
    return ", ".join(parts)


def _table(plan: Plan) -> str:
    s = plan.summary()
    lines = [
        f"mission      {s['mission_name']}  (plan {s['plan_id']})",
        f"profile      {_profile_words(s['profile'])}, {s['control_rate_hz']:g} Hz",
        f"duration     {s['duration_s']:.3f} s over {s['n_segments']} segments, "
        f"{s['path_length_mm']:.1f} mm, {s['n_samples']} samples",
        f"cable speed  L2 {s['peak_cable_speed_mm_s']['L2']:.1f}, "
        f"L3 {s['peak_cable_speed_mm_s']['L3']:.1f} mm/s peak",
        f"cable accel  L2 {s['peak_cable_accel_mm_s2']['L2']:.1f}, "
        f"L3 {s['peak_cable_accel_mm_s2']['L3']:.1f} mm/s^2 peak",
        f"tensions     T2 {s['tension_min_n']['T2']:.1f}..{s['tension_max_n']['T2']:.1f} N, "
        f"T3 {s['tension_min_n']['T3']:.1f}..{s['tension_max_n']['T3']:.1f} N, "
        f"lowest margin {s['lowest_tension_margin_n']:.2f} N",
        "",
        " seg  from (mm)           to (mm)             length mm  time s  peak mm/s",
    ]
    for seg in plan.segments:
        lines.append(
            f" {seg.index + 1:>3}  ({seg.start_mm[0]:6.0f}, {seg.start_mm[1]:6.0f})  "
            f"-> ({seg.end_mm[0]:6.0f}, {seg.end_mm[1]:6.0f})  {seg.length_mm:10.1f}  "
            f"{seg.duration_s:6.3f}  {seg.peak_speed_mm_s:9.1f}"
        )
    for seg in plan.segments:  # time-optimal and s-curve profiles say what limits them
        lines += [f" {seg.index + 1:>3}  {words}" for words in seg.limited_by]
    lines += _settle_lines(s["settle"])
    lines += [f"warning: {w}" for w in plan.warnings]
    return "\n".join(lines)


def _settle_lines(settle: dict[str, Any]) -> list[str]:
    lines = ["", " stop  lowest mode Hz  blur px at arrival  settle s  extra hold s"]
    for stop in settle["stops"]:
        hz, blur, wait, extra = (
            stop[k] for k in ("lowest_mode_hz", "blur_px_at_arrival", "settle_s", "extra_hold_s")
        )
        if hz is None or blur is None or wait is None or extra is None:
            lines.append(f" {stop['segment'] + 1:>4}  no sway mode at this pose")
            continue
        lines.append(
            f" {stop['segment'] + 1:>4}  {hz:13.1f}  {blur:18.2f}  {wait:8.2f}  {extra:11.2f}"
        )
    if settle["time_to_last_sharp_s"] is not None:
        lines.append(f"last sharp picture at {settle['time_to_last_sharp_s']:.2f} s")
    return lines


def _options_table(options: list[SettleOption]) -> str:
    lines = [" profile       shaping  plan s  last sharp s  extra hold s"]
    for o in options:
        if o.refused:
            lines.append(f" {o.kind:<12}  {o.shaping or '-':<7}  refused: {o.refused}")
        else:
            lines.append(
                f" {o.kind:<12}  {o.shaping or '-':<7}  {o.duration_s:6.2f}  "
                f"{o.time_to_last_sharp_s:12.2f}  {o.extra_hold_s:12.2f}"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cdpr_core", description=__doc__)
    parser.add_argument("mission", type=Path, help="mission file (JSON)")
    parser.add_argument(
        "--robot",
        type=Path,
        help=f"robot file (default: the mission's, else "
        f"{DEFAULT_ROBOT} when present, else the built-in default)",
    )
    parser.add_argument(
        "--plant",
        type=Path,
        help=f"plant file: resolves tube + elevation waypoints at its station (default: "
        f"{DEFAULT_PLANT} when the mission has such waypoints and it is present)",
    )
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument(
        "--settle",
        action="store_true",
        help="compare profile kinds and shaping by the time to the last sharp picture",
    )
    args = parser.parse_args(argv)
    try:
        mission = Mission.load(args.mission)
        robot_path = args.robot or (DEFAULT_ROBOT if mission.robot is None else None)
        robot = RobotConfig.load(robot_path) if robot_path and robot_path.exists() else None
        if args.robot and robot is None:
            raise CdprError(f"{args.robot}: no such robot file")
        plant_path = args.plant or (
            DEFAULT_PLANT if any(w.in_tube_form for w in mission.waypoints) else None
        )
        plant = None
        if plant_path is not None:
            if not plant_path.exists():
                raise CdprError(f"{plant_path}: no such plant file")
            plant = Plant.load(plant_path, robot or mission.robot or RobotConfig())
        plan = plan_mission(mission, robot, plant=plant)
    except PlanningError as exc:
        print(str(exc), file=sys.stderr)
        return 3
    except CdprError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.settle:
        options = compare_settle(mission, plan.robot)
        if args.json:
            print(json.dumps([o.to_dict() for o in options], indent=2))
        else:
            print(_options_table(options))
        return 0
    print(json.dumps(plan.summary(), indent=2) if args.json else _table(plan))
    return 0


if __name__ == "__main__":
    sys.exit(main())
