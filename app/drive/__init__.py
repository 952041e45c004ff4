"""The drive: a small protocol a real CiA 402 / EtherCAT drive could implement, and a
simulator built the way a real drive behaves (see docs/drive.md)."""

from app.drive.backend import DriveBackend
from app.drive.errors import DriveError, DriveStateError
from app.drive.faults import EMCY_CODES, Fault, FaultCode, FaultKind
from app.drive.motion import Motion
from app.drive.protocol import Drive, DriveEvent, DriveTelemetry, DriveTrace, FaultInjector
from app.drive.simulator import SimulatedDrive, SimulatorConfig
from app.drive.state_machine import Command, DriveState
from app.drive.winch import ServoTuning

__all__ = [
    "EMCY_CODES",
    "Command",
    "Drive",
    "DriveBackend",
    "DriveError",
    "DriveEvent",
    "DriveState",
    "DriveStateError",
    "DriveTelemetry",
    "DriveTrace",
    "Fault",
    "FaultCode",
    "FaultInjector",
    "FaultKind",
    "Motion",
    "ServoTuning",
    "SimulatedDrive",
    "SimulatorConfig",
]
