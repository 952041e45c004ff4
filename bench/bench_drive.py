"""Simulated drive speed and tracking: the paper's mission (38.658 s at 1 kHz) in simulated time.

Run: ``.venv/bin/python bench/bench_drive.py``. Prints medians over repeats of

- the drive alone: stream the mission's setpoints and ``sync`` until it has run, per chunk size;
- the whole dispatcher with its SQLite record (a temporary file), simulated clock;
- tracking: following error of L2, L3 and the path error of the position estimated from the
  string pots L1, L4 against the plan, ideal sensors and with 0.05 mm noise, 0.01 mm steps.

The robot is the default one with its home moved to the mission's start (200, 1300) mm, so
there is no approach leg and the figure is the mission's alone.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from app.drive import SimulatedDrive, SimulatorConfig
from app.runs import Dispatcher, RunStore
from cdpr_core import Mission, Plan, RobotConfig, plan_mission

ROOT = Path(__file__).resolve().parent.parent
REPEATS = 5
SETTLE_CYCLES = 500


def robot_homed_at_start() -> RobotConfig:
    robot = RobotConfig.load(ROOT / "missions" / "robot.json")
    return robot.model_copy(update={"home_x_mm": 200.0, "home_y_mm": 1300.0})


def drive_alone(robot: RobotConfig, plan: Plan, config: SimulatorConfig) -> dict[str, float]:
    drive = SimulatedDrive(robot, config)
    drive.enable()
    drive.home()
    start = time.perf_counter()
    drive.stream_setpoints(plan.setpoints_mm)
    drive.end_stream()
    traces, left = [], plan.t_s.size + SETTLE_CYCLES
    while left > 0:
        traces.append(drive.sync(min(config.chunk_cycles, left)))
        left -= config.chunk_cycles
    wall = time.perf_counter() - start
    seq = np.concatenate([t.sequence for t in traces])
    pos = np.concatenate([t.position_mm for t in traces])
    fe = np.concatenate([t.following_error_mm for t in traces])
    ran = seq >= 0
    path = np.hypot(*(pos[ran] - plan.position_mm[seq[ran]]).T)
    final = float(np.hypot(*(pos[-1] - plan.position_mm[-1])))
    return {
        "wall_s": wall,
        "fe_max_mm": float(np.abs(fe).max()),
        "path_max_mm": float(path.max()),
        "path_rms_mm": float(np.sqrt(np.mean(path**2))),
        "final_mm": final,
    }


def dispatcher_run(robot: RobotConfig, plan: Plan) -> float:
    with tempfile.TemporaryDirectory() as folder:
        store = RunStore(Path(folder) / "runs.sqlite3")
        drive = SimulatedDrive(robot)
        drive.enable()
        drive.home()
        dispatcher = Dispatcher(drive, store, robot, clock="simulated")
        dispatcher.start()
        start = time.perf_counter()
        run = dispatcher.dispatch(plan)
        info = dispatcher.wait(run.run_id, timeout_s=120)
        wall = time.perf_counter() - start
        dispatcher.stop()
        store.close()
        assert info.state == "completed", info
    return wall


def main() -> None:
    robot = robot_homed_at_start()
    plan = plan_mission(Mission.load(ROOT / "missions" / "paper_example.json"), robot)
    print(f"paper mission: {plan.duration_s:.3f} s, {plan.t_s.size} cycles at 1 kHz")
    print("\ndrive alone (stream + sync), ideal sensors:")
    for chunk in (20, 50, 100, 200):
        config = SimulatorConfig(chunk_cycles=chunk)
        runs = [drive_alone(robot, plan, config) for _ in range(REPEATS)]
        wall = statistics.median(r["wall_s"] for r in runs)
        print(
            f"  chunk {chunk:>3} cycles: {wall * 1000:7.1f} ms wall, "
            f"{plan.duration_s / wall:6.0f}x real time"
        )
    ideal = drive_alone(robot, plan, SimulatorConfig())
    noisy = drive_alone(
        robot, plan, SimulatorConfig(sensor_noise_mm=0.05, sensor_resolution_mm=0.01)
    )
    print("\ntracking (chunk 200):")
    for name, r in (("ideal sensors", ideal), ("0.05 mm noise, 0.01 mm steps", noisy)):
        print(
            f"  {name:<30} following error max {r['fe_max_mm']:.3f} mm; path error (estimate "
            f"vs plan) max {r['path_max_mm']:.3f} mm, rms {r['path_rms_mm']:.3f} mm; "
            f"final {r['final_mm']:.3f} mm"
        )
    walls = [dispatcher_run(robot, plan) for _ in range(REPEATS)]
    print(
        f"\ndispatcher + SQLite record, simulated clock: {statistics.median(walls) * 1000:.0f} ms "
        f"wall (median of {REPEATS}; best {min(walls) * 1000:.0f} ms)"
    )


if __name__ == "__main__":
    main()
