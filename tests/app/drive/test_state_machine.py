"""The CiA 402 state machine of the simulated drive: transitions, refusals in words."""

from __future__ import annotations

import numpy as np
import pytest

from app.drive import Command, Drive, DriveState, SimulatedDrive
from app.drive.errors import DriveStateError
from app.drive.state_machine import TRANSITIONS, next_state
from cdpr_core import RobotConfig

S = DriveState


def test_states_are_the_cia402_names() -> None:
    assert [s.value for s in DriveState] == [
        "switch_on_disabled",
        "ready_to_switch_on",
        "switched_on",
        "operation_enabled",
        "quick_stop_active",
        "fault_reaction_active",
        "fault",
    ]


def test_the_simulator_is_a_drive(robot: RobotConfig) -> None:
    assert isinstance(SimulatedDrive(robot), Drive)


def test_enable_walks_transitions_2_3_4_and_disable_goes_back(robot: RobotConfig) -> None:
    drive = SimulatedDrive(robot)
    assert drive.state is S.SWITCH_ON_DISABLED and not drive.telemetry().homed
    drive.enable()
    assert drive.state is S.OPERATION_ENABLED
    messages = [e.message for e in drive.sync(1).events]
    assert [m.split(": ")[1] for m in messages] == [
        "shutdown (transition 2)",
        "switch_on (transition 3)",
        "enable_operation (transition 4)",
    ]
    drive.disable()
    assert drive.state is S.SWITCH_ON_DISABLED
    drive.disable()  # idempotent
    assert drive.state is S.SWITCH_ON_DISABLED


def test_single_commands_follow_the_table(robot: RobotConfig) -> None:
    drive = SimulatedDrive(robot)
    assert drive.command("shutdown") is S.READY_TO_SWITCH_ON
    assert drive.command(Command.SWITCH_ON) is S.SWITCHED_ON
    assert drive.command(Command.ENABLE_OPERATION) is S.OPERATION_ENABLED
    assert drive.command(Command.DISABLE_OPERATION) is S.SWITCHED_ON
    assert drive.command(Command.SHUTDOWN) is S.READY_TO_SWITCH_ON


def test_a_command_the_state_does_not_allow_is_refused_in_words(robot: RobotConfig) -> None:
    drive = SimulatedDrive(robot)
    with pytest.raises(DriveStateError, match="cannot enable_operation while switch_on_disabled"):
        drive.command("enable_operation")
    with pytest.raises(DriveStateError, match="allowed in switch_on_disabled: shutdown"):
        next_state(S.SWITCH_ON_DISABLED, Command.SWITCH_ON)


def test_every_transition_leads_to_a_state_and_fault_only_resets() -> None:
    assert {cmd for (state, cmd) in TRANSITIONS if state is S.FAULT} == {Command.FAULT_RESET}
    assert all(isinstance(target, DriveState) for target, _ in TRANSITIONS.values())


def test_quick_stop_then_enable_operation_is_transition_16(drive: SimulatedDrive) -> None:
    drive.quick_stop()
    assert drive.state is S.QUICK_STOP_ACTIVE
    drive.enable()
    assert drive.state is S.OPERATION_ENABLED
    assert any("transition 16" in e.message for e in drive.sync(1).events)


def test_motion_needs_operation_enabled_and_homing(robot: RobotConfig) -> None:
    drive = SimulatedDrive(robot)
    setpoints = np.full((5, 2), 1118.0)
    with pytest.raises(DriveStateError, match="accepted only in operation_enabled"):
        drive.stream_setpoints(setpoints)
    with pytest.raises(DriveStateError, match="enable it before homing"):
        drive.home()
    drive.enable()
    with pytest.raises(DriveStateError, match="not homed: home it before moving"):
        drive.stream_setpoints(setpoints)
    drive.home()
    drive.stream_setpoints(setpoints)


def test_homing_sets_the_lengths_of_the_home_pose(robot: RobotConfig) -> None:
    drive = SimulatedDrive(robot, None)
    drive.enable()
    drive.home()
    telemetry = drive.telemetry()
    assert telemetry.homed
    np.testing.assert_allclose(telemetry.drive_position_mm, robot.home_mm, atol=1e-9)
    np.testing.assert_allclose(telemetry.position_mm, robot.home_mm, atol=1e-9)


def test_fault_reset_outside_fault_and_bad_setpoints_are_refused(drive: SimulatedDrive) -> None:
    with pytest.raises(DriveStateError, match="not in fault: there is nothing to reset"):
        drive.fault_reset()
    with pytest.raises(ValueError, match=r"shape \(k, 2\)"):
        drive.stream_setpoints(np.ones(3))
    with pytest.raises(ValueError, match="positive finite"):
        drive.stream_setpoints(np.array([[np.nan, 1.0]]))


def test_configure_checks_its_numbers(drive: SimulatedDrive) -> None:
    with pytest.raises(ValueError, match="control_rate_hz must be a positive"):
        drive.configure(0.0, 100.0)
    drive.configure(500.0, 250.0)
    assert drive.telemetry().control_rate_hz == 500.0
    assert drive.telemetry().quick_stop_decel_mm_s2 == 250.0


def test_telemetry_is_plain_json(drive: SimulatedDrive) -> None:
    data = drive.telemetry().to_dict()
    assert data["state"] == "operation_enabled"
    assert set(data["cable_length_mm"]) == {"L1", "L2", "L3", "L4"}
    assert set(data["tension_n"]) == {"T2", "T3"}
    assert data["x_mm"] == pytest.approx(1000.0)
