"""The drive's state as an operator reads it: one line of words and the next step.

The page, the scene and REST all show this one text, so nobody meets the CiA 402 names
(they stay in ``cia402`` for a tooltip and for engineers).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from app.drive.protocol import DriveTelemetry
from app.drive.state_machine import DriveState as S

OFF = frozenset({S.SWITCH_ON_DISABLED, S.READY_TO_SWITCH_ON, S.SWITCHED_ON})


@dataclass(frozen=True)
class DriveStatus:
    label: str  # "Drive off", "Ready, not homed", "Ready", "Stopping", "Fault: ...", ...
    next_step: str | None  # what the operator does next, in words; None while it moves
    cia402: str  # the state machine's own name, for a tooltip

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def drive_status(telemetry: DriveTelemetry, estop_latched_at: str | None) -> DriveStatus:
    state = telemetry.state
    if estop_latched_at is not None:
        after = "" if state in OFF or state is S.FAULT else " once the platform is at rest"
        return DriveStatus(
            "Emergency stop latched", f"Acknowledge the emergency stop{after}", str(state)
        )
    if state is S.FAULT:
        words = telemetry.fault.message if telemetry.fault is not None else "unknown fault"
        return DriveStatus(f"Fault: {words}", "Reset the fault, then Enable", str(state))
    if state in (S.FAULT_REACTION_ACTIVE, S.QUICK_STOP_ACTIVE):
        return DriveStatus("Stopping", None, str(state))
    if state in OFF:
        return DriveStatus("Drive off", "Enable the drive", str(state))
    if not telemetry.homed:
        return DriveStatus("Ready, not homed", "Home the drive", str(state))
    if not telemetry.at_rest:
        return DriveStatus("Moving", None, str(state))
    return DriveStatus("Ready", "Dispatch a plan", str(state))
