"""The drive the console runs, from its settings: the simulator, or CiA 402 over CANopen."""

from __future__ import annotations

from app.drive.canopen.master import CanopenDrive, Pacing
from app.drive.canopen.twin import DriveTwin
from app.drive.protocol import Drive
from app.drive.simulator import SimulatedDrive
from app.settings import Settings
from cdpr_core import RobotConfig


def build_drive(settings: Settings, robot: RobotConfig) -> Drive:
    """The drive of ``settings.drive``, started (typed as the protocol: the type checker
    holds both implementations to it).

    For CANopen every setting is checked before the bus is touched (CanopenConfigError in
    words), so a bad one starts nothing. On the ``virtual`` interface the drive twin (the
    simulator as CiA 402 slaves) joins the bus first; on a real adapter the drives are there.
    """
    if settings.drive == "simulated":
        return SimulatedDrive(robot)
    pacing: Pacing = "lockstep" if settings.clock == "simulated" else "realtime"
    twin = None
    drive = CanopenDrive(
        robot,
        tuple(settings.can_node_ids),
        settings.can_interface,
        settings.can_channel,
        settings.can_cycle_period_ms,
        pacing=pacing,
    )
    if settings.can_interface == "virtual":
        twin = DriveTwin(
            SimulatedDrive(robot), drive.node_ids, settings.can_interface, settings.can_channel
        )
        twin.start()
        drive.twin, drive.owns_twin = twin, True
    try:
        drive.start()
    except Exception:
        if twin is not None:
            twin.stop()
        raise
    return drive
