"""A run whose process is killed is found interrupted, with its record, after a restart."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import threading
from pathlib import Path

from app.drive import SimulatedDrive
from app.runs import Dispatcher, RunState, RunStore
from cdpr_core import RobotConfig

ROOT = Path(__file__).resolve().parents[3]

CHILD = """
import sys, time
from app.drive import SimulatedDrive
from app.runs import Dispatcher, RunStore
from cdpr_core import Mission, RobotConfig, plan_mission

database, robot_file, mission_file = sys.argv[1:4]
robot = RobotConfig.load(robot_file)
store = RunStore(database)
drive = SimulatedDrive(robot)
dispatcher = Dispatcher(drive, store, robot, clock="realtime")
dispatcher.start()
drive.enable()
drive.home()
run = dispatcher.dispatch(plan_mission(Mission.load(mission_file), robot))
while len(store.telemetry(run.run_id)) < 10:  # running, with some of it on disk
    time.sleep(0.01)
print(run.run_id, flush=True)
time.sleep(600)
"""


def test_a_killed_run_is_interrupted_with_its_events_after_a_restart(
    tmp_path: Path, robot: RobotConfig
) -> None:
    database = tmp_path / "runs.sqlite3"
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    child = subprocess.Popen(
        [
            sys.executable,
            str(script),
            str(database),
            str(ROOT / "missions" / "robot.json"),
            str(ROOT / "missions" / "paper_example.json"),
        ],
        stdout=subprocess.PIPE,
        text=True,
        env=env,
        cwd=tmp_path,
    )
    guard = threading.Timer(60.0, child.kill)  # a hung child must not hang the test run
    guard.start()
    try:
        run_id = child.stdout.readline().strip() if child.stdout else ""
        assert run_id, "the child process did not start its run"
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
    finally:
        guard.cancel()
        if child.poll() is None:
            child.kill()
            child.wait()
        if child.stdout:
            child.stdout.close()
    assert child.returncode == -signal.SIGKILL

    with sqlite3.connect(database) as raw:  # as the dead process left it
        assert raw.execute("SELECT state FROM runs").fetchone()[0] == "running"
        events_before = raw.execute("SELECT COUNT(*) FROM run_events").fetchone()[0]
        telemetry_before = raw.execute("SELECT COUNT(*) FROM run_telemetry").fetchone()[0]
    assert events_before >= 2 and telemetry_before >= 10

    store = RunStore(database)
    dispatcher = Dispatcher(SimulatedDrive(robot), store, robot, clock="simulated")
    dispatcher.start()
    try:
        assert [info.run_id for info in dispatcher.recovered] == [run_id]
        info = dispatcher.get_run(run_id)
        assert info.state is RunState.INTERRUPTED
        assert info.reason is not None and "last known position" in info.reason
        events = dispatcher.events(run_id)
        assert len(events) == events_before + 1
        assert [e["data"].get("state") for e in events if e["kind"] == "state"] == [
            "queued",
            "running",
            "interrupted",
        ]
        assert events[-1]["data"]["last_position_mm"] is not None
        assert len(dispatcher.telemetry(run_id)) == telemetry_before
    finally:
        dispatcher.stop()
        store.close()
