"""The drive's state in an operator's words, with the next step, from the real simulator."""

from __future__ import annotations

from app.drive import SimulatedDrive
from app.drive.status_words import drive_status
from cdpr_core import RobotConfig


def test_each_state_reads_in_words_with_its_next_step() -> None:
    drive = SimulatedDrive(RobotConfig.load("missions/robot.json"))
    off = drive_status(drive.telemetry(), None)
    assert (off.label, off.next_step, off.cia402) == (
        "Drive off",
        "Enable the drive",
        "switch_on_disabled",
    )
    drive.enable()
    assert drive_status(drive.telemetry(), None).label == "Ready, not homed"
    assert drive_status(drive.telemetry(), None).next_step == "Home the drive"
    drive.home()
    ready = drive_status(drive.telemetry(), None)
    assert (ready.label, ready.next_step) == ("Ready", "Dispatch a plan")
    latched = drive_status(drive.telemetry(), "2026-12-18T11:50:00.000+00:00")
    assert latched.label == "Emergency stop latched" and "Acknowledge" in str(latched.next_step)
    drive.disable()
    assert drive_status(drive.telemetry(), None).label == "Drive off"
