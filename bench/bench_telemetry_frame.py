"""What the telemetry socket's frame costs to make: the typed Snapshot to JSON.

Run: ``PYTHONPATH=. .venv/bin/python bench/bench_telemetry_frame.py``. The socket makes
one frame per half period (every 20 ms) on the event loop, shared by every subscriber
(app/api/telemetry.py), so this is the event loop's cost of the live feed. Prints the
median and p99 of ``TelemetryFrame.of(snapshot).model_dump_json()`` (today's path) beside
``json.dumps`` of the dict the socket sent before (``DriveTelemetry.to_dict()`` and the
run's), for a snapshot taken mid-run on the simulated drive.
"""

from __future__ import annotations

import json
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from app.api.drive_models import TelemetryFrame
from app.drive import SimulatedDrive
from app.runs import Dispatcher, RunStore
from app.runs.snapshot import Snapshot
from cdpr_core import Mission, RobotConfig, plan_mission

ROOT = Path(__file__).resolve().parents[1]
REPEAT = 5000


def _old_dict(snap: Snapshot) -> dict[str, Any]:
    """The dict ``Dispatcher.snapshot()`` returned before it was typed."""
    run = snap.run
    return {
        "at": snap.at,
        "drive": snap.drive.to_dict(),
        "run_id": snap.run_id,
        "run_state": None if snap.run_state is None else str(snap.run_state),
        "progress": snap.progress,
        "run": None if run is None else run.to_dict(),
        "cadence": snap.cadence.to_dict(),
        "estop_latched_at": snap.estop_latched_at,
        "status": snap.status.to_dict(),
    }


def _times_us(make: Any) -> list[float]:
    out = []
    for _ in range(REPEAT):
        t0 = time.perf_counter()
        make()
        out.append((time.perf_counter() - t0) * 1e6)
    return sorted(out)


def main() -> None:
    robot = RobotConfig.load(ROOT / "missions" / "robot.json")
    plan = plan_mission(Mission.load(ROOT / "missions" / "paper_example.json"), robot)
    drive = SimulatedDrive(robot)
    drive.enable()
    drive.home()
    with tempfile.TemporaryDirectory() as folder:
        store = RunStore(Path(folder) / "runs.sqlite3")
        dispatcher = Dispatcher(drive, store, robot, clock="simulated")
        dispatcher.dispatch(plan)
        for _ in range(20):
            dispatcher.tick()
        snap = dispatcher.snapshot()
        new = _times_us(lambda: TelemetryFrame.of(snap).model_dump_json())
        old = _times_us(lambda: json.dumps(_old_dict(snap)))
        take = _times_us(dispatcher.snapshot)
        dispatcher.stop()
        store.close()
    assert json.loads(TelemetryFrame.of(snap).model_dump_json()) == json.loads(
        json.dumps(_old_dict(snap))
    ), "the frame's JSON differs from before"
    for name, times in (
        ("TelemetryFrame.of(snapshot).model_dump_json()", new),
        ("json.dumps(the old snapshot dict)", old),
        ("Dispatcher.snapshot() (idle loop)", take),
    ):
        p99 = times[int(0.99 * len(times))]
        print(f"{name:48s} median {statistics.median(times):7.1f} us  p99 {p99:7.1f} us")
    print("same JSON as before: yes (checked)")


if __name__ == "__main__":
    main()
