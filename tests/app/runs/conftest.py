"""A run store on a temporary file, a ready simulated drive and a simulated-clock dispatcher."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from app.drive import SimulatedDrive
from app.runs import Dispatcher, RunStore
from cdpr_core import Mission, Plan, ProfileSpec, RobotConfig, Waypoint, plan_mission


@pytest.fixture
def store(tmp_path: Path) -> Iterator[RunStore]:
    runs = RunStore(tmp_path / "runs.sqlite3")
    yield runs
    runs.close()


@pytest.fixture
def drive(robot: RobotConfig) -> SimulatedDrive:
    sim = SimulatedDrive(robot)
    sim.enable()
    sim.home()
    return sim


@pytest.fixture
def dispatcher(drive: SimulatedDrive, store: RunStore, robot: RobotConfig) -> Iterator[Dispatcher]:
    """Not started: tests tick it themselves, which makes every run deterministic."""
    runs = Dispatcher(drive, store, robot, clock="simulated")
    yield runs
    runs.stop()


@pytest.fixture
def dwell_plan(robot: RobotConfig) -> Plan:
    """Three defects from the home position, each with a dwell for the camera."""
    mission = Mission(
        name="three tubes",
        waypoints=[
            Waypoint(x_mm=1000, y_mm=1000, dwell_s=0.5, label="tube 1"),
            Waypoint(x_mm=1500, y_mm=900, dwell_s=1.0, label="tube 7"),
            Waypoint(x_mm=600, y_mm=800, dwell_s=0.3),
        ],
        profile=ProfileSpec(kind="trapezoid", v_max_mm_s=200, a_max_mm_s2=400),
    )
    return plan_mission(mission, robot)


def tick_until(dispatcher: Dispatcher, done: Callable[[], bool], max_ticks: int = 2000) -> None:
    for _ in range(max_ticks):
        if done():
            return
        dispatcher.tick()
    raise AssertionError(f"not done after {max_ticks} ticks")


def drive_time_s(dispatcher: Dispatcher) -> float:
    return dispatcher.drive.telemetry().t_s
