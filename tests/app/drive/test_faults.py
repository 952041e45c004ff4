"""Each injected cause is detected as a real drive would, stops the motion and says why."""

from __future__ import annotations

import numpy as np
import pytest

from app.drive import DriveState, FaultCode, FaultKind, SimulatedDrive, SimulatorConfig
from app.drive.errors import DriveStateError
from app.drive.faults import disturbance_for
from cdpr_core import RobotConfig, driven_tensions_n

from .conftest import events, line_plan, ready_drive, run

S = DriveState

EXPECTED = {
    "following_error": (S.FAULT, FaultCode.FOLLOWING_ERROR, "L3 following error"),
    "slack_cable": (S.FAULT, FaultCode.SLACK_CABLE, "going slack"),
    "overload": (S.FAULT, FaultCode.OVERLOAD, "above the 200 N maximum"),
    "sensor_dropout": (S.FAULT, FaultCode.SENSOR_MISMATCH, "string pot L1 reads 0.0 mm"),
    "sensor_jump": (S.FAULT, FaultCode.SENSOR_MISMATCH, "string pot L4 reads"),
    "stalled_feeder": (S.QUICK_STOP_ACTIVE, None, "setpoint stream lost"),
    "power_loss": (S.FAULT, FaultCode.POWER_LOSS, "DC link voltage collapsed"),
}


def test_the_kind_names_are_the_ones_the_api_exposes() -> None:
    assert {k.value for k in FaultKind} == set(EXPECTED)


def _feed_and_run(drive: SimulatedDrive, robot: RobotConfig, seconds: float) -> list:
    """Stream a line 100 setpoints at a time, as a fieldbus master would, for ``seconds``."""
    plan = line_plan(robot, (1000.0, 1000.0), (1700.0, 1000.0))
    sp, traces = plan.setpoints_mm, []
    for i in range(0, round(seconds * 1000), 100):
        if drive.state is S.OPERATION_ENABLED and i < sp.shape[0]:
            drive.stream_setpoints(sp[i : i + 100])
        traces.append(drive.sync(100))
    return traces


@pytest.mark.parametrize("kind", list(EXPECTED))
def test_an_injected_fault_is_detected_stops_and_is_reported(robot, kind) -> None:
    drive = ready_drive(robot)
    drive.inject_fault(kind, after_s=1.0)  # while cruising at 200 mm/s
    traces = _feed_and_run(drive, robot, 3.5)
    state, code, words = EXPECTED[kind]
    telemetry = drive.telemetry()
    assert telemetry.state is state
    assert telemetry.at_rest and max(map(abs, telemetry.cable_speed_mm_s)) < 0.5
    if code is None:
        assert words in (telemetry.stop_reason or "")
    else:
        assert telemetry.fault is not None and telemetry.fault.code is code
        assert words in telemetry.fault.message
        assert telemetry.fault.t_s >= 1.0
        assert any(text.startswith(f"fault: {telemetry.fault.message}") for text in events(traces))
        assert telemetry.fault.to_dict()["emcy_code"].startswith("0x")


def test_power_loss_loses_the_homing_and_reset_brings_the_drive_back(robot) -> None:
    drive = ready_drive(robot)
    drive.inject_fault("power_loss")
    run(drive, 10)
    assert drive.state is S.FAULT and not drive.telemetry().homed
    with pytest.raises(DriveStateError, match="reset the fault first, then enable it"):
        drive.enable()
    with pytest.raises(DriveStateError, match="reset the fault first"):
        drive.inject_fault("overload")
    drive.fault_reset()
    assert drive.state is S.SWITCH_ON_DISABLED and drive.telemetry().injected_faults == ()
    drive.enable()
    drive.home()
    run(drive, 100)
    assert drive.state is S.OPERATION_ENABLED and drive.telemetry().homed


def test_a_fault_needs_motion_to_show_when_it_is_a_jam(drive: SimulatedDrive) -> None:
    drive.inject_fault("following_error")
    run(drive, 500)  # a jammed drum holding still has no following error
    assert drive.state is S.OPERATION_ENABLED
    assert drive.telemetry().injected_faults == ("following_error",)
    drive.clear_fault()
    assert drive.telemetry().injected_faults == ()


def test_unknown_kinds_and_bad_times_are_refused(drive: SimulatedDrive) -> None:
    with pytest.raises(ValueError, match="unknown fault kind 'melting': use one of"):
        drive.inject_fault("melting")
    with pytest.raises(ValueError, match="after_s must be a finite number >= 0"):
        drive.inject_fault("overload", after_s=-1.0)


def test_faults_can_be_set_up_by_configuration(robot: RobotConfig) -> None:
    drive = SimulatedDrive(robot, SimulatorConfig(faults=(("power_loss", 0.5),)))
    run(drive, 400)
    assert drive.state is S.SWITCH_ON_DISABLED
    run(drive, 200)
    assert drive.state is S.FAULT


def test_the_injected_loads_are_beyond_the_limits_everywhere(robot: RobotConfig) -> None:
    x, y = np.meshgrid(np.linspace(100, 1900, 40), np.linspace(100, 1400, 30))
    grid = np.column_stack([x.ravel(), y.ravel()])
    for kind, check in (
        (FaultKind.SLACK_CABLE, lambda t: t.max(axis=1) < robot.tension_min_n),
        (FaultKind.OVERLOAD, lambda t: t.max(axis=1) > robot.tension_max_n),
    ):
        accel = np.array(disturbance_for([kind], robot).external_accel_mm_s2(robot))
        tension = driven_tensions_n(robot, grid, np.broadcast_to(accel, grid.shape))
        assert check(tension).all(), kind


def test_cable_lengths_that_meet_no_pose_are_a_fault(drive: SimulatedDrive) -> None:
    drive._winch.place(np.array([500.0, 500.0]))  # a cable slipped: L2 + L3 < W
    run(drive, 10)
    fault = drive.telemetry().fault
    assert drive.state is S.FAULT and fault is not None
    assert fault.code is FaultCode.CABLE_GEOMETRY and "meet no pose" in fault.message
