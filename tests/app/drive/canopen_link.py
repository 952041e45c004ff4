"""A drive twin and a CANopen master on a virtual bus of their own, for the link's tests."""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from contextlib import contextmanager

from app.drive import SimulatedDrive, SimulatorConfig
from app.drive.canopen.master import CanopenDrive, Pacing
from app.drive.canopen.twin import DriveTwin
from cdpr_core import RobotConfig


@contextmanager
def canopen_link(
    robot: RobotConfig,
    *,
    ready: bool = True,
    pacing: Pacing = "lockstep",
    config: SimulatorConfig | None = None,
    cycle_period_ms: float = 4.0,
) -> Iterator[CanopenDrive]:
    """Twin and master joined on a fresh channel; enabled and homed when ``ready``."""
    channel = f"test-{uuid.uuid4().hex[:8]}"  # tests never hear each other's frames
    twin = DriveTwin(SimulatedDrive(robot, config), (2, 3), "virtual", channel)
    twin.start()
    drive = CanopenDrive(
        robot, (2, 3), "virtual", channel, cycle_period_ms, pacing=pacing, twin=twin
    )
    try:
        drive.start()
        if ready:
            drive.enable()
            drive.home()
        yield drive
    finally:
        drive.close()
        twin.stop()
