"""Run-database size: bytes per run-minute at full rate and after decimation, and a year.

Runs a real mission through the dispatcher (simulated clock: as fast as the CPU allows,
the same rows as a realtime run) into a real SQLite file, measures the file, decimates
the run as the retention pass would, and measures again (VACUUM INTO a copy, so free
pages do not count). Usage: python bench/storage.py [--minutes 5] [--days-kept 30]
"""

from __future__ import annotations

import argparse
import sqlite3
import tempfile
from datetime import UTC, datetime, timedelta
from pathlib import Path

from app.drive import SimulatedDrive
from app.runs import Dispatcher, RunStore
from app.runs.retention import prune_once
from cdpr_core import Mission, ProfileSpec, RobotConfig, Waypoint, plan_mission

ROOT = Path(__file__).resolve().parents[1]


def raster(minutes: float) -> Mission:
    """Back and forth across the wall with a dwell at each end, ``minutes`` long or so."""
    waypoints, y, i = [], 500.0, 0
    per_leg_s = 1200 / 200 + 2 + 1.0  # move at 200 mm/s, accelerations, a 1 s dwell
    for _ in range(max(2, round(minutes * 60 / per_leg_s))):
        x = 400.0 if i % 2 == 0 else 1600.0
        waypoints.append(Waypoint(x_mm=x, y_mm=y, dwell_s=1.0, label=f"tube {i}"))
        y, i = (500.0 if y >= 1400 else y + 10.0), i + 1
    return Mission(
        name="storage bench",
        waypoints=waypoints,
        profile=ProfileSpec(kind="trapezoid", v_max_mm_s=200, a_max_mm_s2=400),
    )


def size_bytes(db: Path) -> int:
    copy = db.with_suffix(".vacuumed")
    copy.unlink(missing_ok=True)
    with sqlite3.connect(db) as raw:
        raw.execute("VACUUM INTO ?", (str(copy),))
    return copy.stat().st_size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=5.0)
    parser.add_argument("--days-kept", type=float, default=30.0, help="full-rate days")
    parser.add_argument("--decimated-hz", type=float, default=1.0)
    parser.add_argument("--hours-a-day", type=float, default=8.0)
    args = parser.parse_args()

    robot = RobotConfig.load(ROOT / "missions" / "robot.json")
    plan = plan_mission(raster(args.minutes), robot)
    with tempfile.TemporaryDirectory() as folder:
        db = Path(folder) / "runs.sqlite3"
        store = RunStore(db)
        empty = size_bytes(db)
        drive = SimulatedDrive(robot)
        drive.enable()
        drive.home()
        dispatcher = Dispatcher(drive, store, robot, clock="simulated")
        dispatcher.start()
        run = dispatcher.dispatch(plan)
        done = dispatcher.wait(run.run_id, timeout_s=3600)
        dispatcher.stop()
        rows = len(store.telemetry(run.run_id))
        full = size_bytes(db) - empty
        later = datetime.now(UTC) + timedelta(days=args.days_kept + 1)
        (decimation,) = prune_once(store, args.days_kept * 86_400, args.decimated_hz, later)
        thin = size_bytes(db) - empty
        store.close()

    minutes = plan.duration_s / 60
    full_per_min, thin_per_min = full / minutes, thin / minutes
    run_minutes_a_day = args.hours_a_day * 60
    day_full = full_per_min * run_minutes_a_day
    day_thin = thin_per_min * run_minutes_a_day
    unpruned_year = day_full * 365
    kept_year = day_full * args.days_kept + day_thin * (365 - args.days_kept)
    print(
        f"run: {done.state}, {minutes:.2f} run-minutes, {rows} telemetry rows "
        f"({rows / plan.duration_s:.1f} a second), {decimation.rows_after} after decimation"
    )
    print(
        f"full rate:  {full / 1e6:.2f} MB, {full_per_min / 1e6:.3f} MB per run-minute, "
        f"{full / rows:.0f} bytes a row"
    )
    print(
        f"decimated:  {thin / 1e6:.3f} MB, {thin_per_min / 1e3:.1f} kB per run-minute "
        f"({args.decimated_hz:g} Hz)"
    )
    print(
        f"a {args.hours_a_day:g}-hour day: {day_full / 1e6:.0f} MB at full rate, "
        f"{day_thin / 1e6:.1f} MB decimated"
    )
    print(f"a year, never pruned: {unpruned_year / 1e9:.0f} GB; with {args.days_kept:g} days "
          f"at full rate and the rest decimated: {kept_year / 1e9:.1f} GB, of which the "
          f"decimated part grows {day_thin * 365 / 1e9:.2f} GB a year")  # fmt: skip


if __name__ == "__main__":
    main()
