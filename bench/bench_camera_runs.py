"""Captures in runs: what the camera costs a run, in simulated time and in real time.

Run: ``.venv/bin/python bench/bench_camera_runs.py [--repeat 5] [--no-realtime]``
(about two minutes). Prints the tables in ``docs/camera.md``.

The mission is the paper's loop (``missions/paper_example.json``) with a 0.5 s dwell at
each of its five stops after the start: five captures. Each run gets a fresh simulated
drive, run store and dispatcher, as the console builds them; "with captures" adds the
camera (``CaptureJobs`` and its render worker process, the console's own).

- **Simulated clock** (``clock="simulated"``, the dispatcher's thread running the drive as
  fast as the CPU allows): the wall time from dispatch until the run has released the
  drive, with and without captures, REPEAT runs each, alternating, after one warm-up run
  each (the warm-up with captures starts the worker process). The pictures are
  rendered meanwhile in the worker; the time until the last one is stored is given too.
- **Real time** (``clock="realtime"``, 50 ticks a second): one run each (alternating,
  ``--realtime-repeat`` times), and the
  dispatcher's cadence counters at its end (``Dispatcher.cadence``: dry cycles, worst
  tick lag, the feeds a wall-clock drive would have waited for).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from app.camera import WallScene  # noqa: E402
from app.camera.worker import RenderWorker  # noqa: E402
from app.drive import SimulatedDrive  # noqa: E402
from app.runs import Dispatcher, RunStore  # noqa: E402
from app.runs.captures import CaptureJobs  # noqa: E402
from app.runs.dispatcher import Clock  # noqa: E402
from cdpr_core import Mission, Plan, Plant, RobotConfig, plan_mission  # noqa: E402

DWELL_S = 0.5


def paper_with_captures(robot: RobotConfig) -> Plan:
    mission = Mission.load(ROOT / "missions" / "paper_example.json")
    waypoints = [
        w if i == 0 else w.model_copy(update={"dwell_s": DWELL_S})
        for i, w in enumerate(mission.waypoints)
    ]
    return plan_mission(mission.model_copy(update={"waypoints": waypoints}), robot)


class Bench:
    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.robot = RobotConfig.load(ROOT / "missions" / "robot.json")
        self.plan = paper_with_captures(self.robot)
        self.scene = WallScene.load(
            Plant.load(ROOT / "missions" / "plant.json"), ROOT / "missions" / "wall_defects.json"
        )
        # One worker for the whole bench, as one console keeps one: started by the warm-up.
        self.worker = RenderWorker(self.scene, self.robot.camera, folder)
        self.n = 0

    def run(self, clock: Clock, captures: bool) -> dict[str, Any]:
        self.n += 1
        store = RunStore(self.folder / f"runs{self.n}.sqlite3")
        cameras = CaptureJobs(store, self.scene, self.worker, self.folder) if captures else None
        drive = SimulatedDrive(self.robot)
        drive.enable()
        drive.home()
        dispatcher = Dispatcher(drive, store, self.robot, clock=clock, cameras=cameras)
        dispatcher.start()
        try:
            t0, cpu0 = time.perf_counter(), time.process_time()
            run_id = dispatcher.dispatch(self.plan).run_id
            info = dispatcher.wait(run_id, timeout_s=300)
            run_s = time.perf_counter() - t0
            cpu_s = time.process_time() - cpu0  # this process only: not the render worker
            stored_s = None
            if cameras is not None:
                assert cameras.wait_idle(120), "the captures were not stored"
                stored_s = time.perf_counter() - t0
                listed = cameras.listing(run_id)
                assert [c["state"] for c in listed] == ["stored"] * 5, listed
            assert str(info.state) == "completed", info
            return {
                "run_s": run_s,
                "cpu_s": cpu_s,
                "stored_s": stored_s,
                "cadence": dispatcher.cadence().to_dict(),
            }
        finally:
            dispatcher.stop()
            if cameras is not None:
                cameras.close(stop_worker=False)
            store.close()

    def close(self) -> None:
        self.worker.close()


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--no-realtime", action="store_true")
    parser.add_argument("--realtime-repeat", type=int, default=1, help="real-time runs each")
    args = parser.parse_args()
    print(
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}; load average before "
        + " ".join(f"{x:.2f}" for x in os.getloadavg())
    )
    with tempfile.TemporaryDirectory() as tmp:
        bench = Bench(Path(tmp))
        try:
            print(
                f"paper mission with five captures (dwell {DWELL_S} s): "
                f"{bench.plan.duration_s:.3f} s planned\n"
            )
            bench.run("simulated", False)
            bench.run("simulated", True)  # starts the worker
            results: dict[bool, list[dict[str, Any]]] = {False: [], True: []}
            for _ in range(args.repeat):
                for captures in (False, True):
                    results[captures].append(bench.run("simulated", captures))
            print("Simulated clock, a run from dispatch to release (wall; this process's CPU):\n")
            print(
                "| captures | runs | median s | min s | max s | CPU median s "
                "| last picture stored, median s |"
            )
            print("|---|---|---|---|---|---|---|")
            medians = {}
            for captures, runs in results.items():
                wall = [r["run_s"] for r in runs]
                cpu = [r["cpu_s"] for r in runs]
                medians[captures] = (statistics.median(wall), min(wall), statistics.median(cpu))
                stored = [r["stored_s"] for r in runs if r["stored_s"] is not None]
                print(
                    f"| {'on' if captures else 'off'} | {len(runs)} | {medians[captures][0]:.3f} "
                    f"| {min(wall):.3f} | {max(wall):.3f} | {medians[captures][2]:.3f} "
                    f"| {f'{statistics.median(stored):.3f}' if stored else '—'} |"
                )
            ratios = [medians[True][i] / medians[False][i] for i in range(3)]
            print(
                f"\nwith captures / without: median wall {ratios[0]:.3f}, fastest run "
                f"{ratios[1]:.3f}, median CPU {ratios[2]:.3f} (target at most 1.10)\n"
            )
            if not args.no_realtime:
                print("Real time, the dispatcher's cadence at the end of each run:\n")
                print(
                    "| captures | run s | ticks | dry cycles | worst tick lag ms "
                    "| wall-clock underrun ticks | starved ms |"
                )
                print("|---|---|---|---|---|---|---|")
                for captures in [False, True] * args.realtime_repeat:
                    r = bench.run("realtime", captures)
                    c = r["cadence"]
                    print(
                        f"| {'on' if captures else 'off'} | {r['run_s']:.2f} | {c['run_ticks']} "
                        f"| {c['buffer_underrun_cycles']} | {1000 * c['max_tick_lag_s']:.1f} "
                        f"| {c['wall_clock_underrun_ticks']} "
                        f"| {1000 * c['wall_clock_starved_s']:.1f} |"
                    )
        finally:
            bench.close()
    print("\nload average after " + " ".join(f"{x:.2f}" for x in os.getloadavg()))


if __name__ == "__main__":
    main()
