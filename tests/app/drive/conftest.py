"""A simulated drive, enabled and homed, and helpers to run it and read its traces."""

from __future__ import annotations

import numpy as np
import pytest

from app.drive import DriveTrace, SimulatedDrive, SimulatorConfig
from cdpr_core import Mission, Plan, ProfileSpec, RobotConfig, Waypoint, plan_mission


def ready_drive(robot: RobotConfig, config: SimulatorConfig | None = None) -> SimulatedDrive:
    drive = SimulatedDrive(robot, config)
    drive.enable()
    drive.home()
    return drive


@pytest.fixture
def drive(robot: RobotConfig) -> SimulatedDrive:
    return ready_drive(robot)


def line_plan(
    robot: RobotConfig,
    start: tuple[float, float],
    end: tuple[float, float],
    v_mm_s: float = 200.0,
    a_mm_s2: float = 400.0,
) -> Plan:
    mission = Mission(
        name="line",
        waypoints=[Waypoint(x_mm=start[0], y_mm=start[1]), Waypoint(x_mm=end[0], y_mm=end[1])],
        profile=ProfileSpec(kind="trapezoid", v_max_mm_s=v_mm_s, a_max_mm_s2=a_mm_s2),
    )
    return plan_mission(mission, robot)


def run(drive: SimulatedDrive, cycles: int, chunk: int = 200) -> list[DriveTrace]:
    traces = []
    while cycles > 0:
        traces.append(drive.sync(min(chunk, cycles)))
        cycles -= chunk
    return traces


def stack(traces: list[DriveTrace], name: str) -> np.ndarray:
    return np.concatenate([getattr(t, name) for t in traces])


def events(traces: list[DriveTrace]) -> list[str]:
    return [f"{e.kind}: {e.message}" for t in traces for e in t.events]
