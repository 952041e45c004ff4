"""The simulated drive moves like a real one: tracking lag, limits, stops along the path."""

from __future__ import annotations

import numpy as np
import pytest

from app.drive import DriveState, SimulatedDrive, SimulatorConfig
from app.drive.winch import WinchPair
from cdpr_core import ProfileSpec, RobotConfig, plan_mission

from .conftest import events, line_plan, ready_drive, run, stack


def test_a_plan_is_tracked_with_a_small_lag(robot: RobotConfig, paper_mission) -> None:
    plan = plan_mission(paper_mission, robot)
    approach = line_plan(robot, (1000.0, 1000.0), (200.0, 1300.0), 200.0, 200.0)
    drive = ready_drive(robot)
    drive.stream_setpoints(approach.setpoints_mm[1:])
    drive.stream_setpoints(plan.setpoints_mm)
    drive.end_stream()
    first = approach.t_s.size - 1
    traces = run(drive, first + plan.t_s.size + 500)
    seq, pos = stack(traces, "sequence"), stack(traces, "position_mm")
    error = stack(traces, "following_error_mm")
    mission = seq >= first
    planned = plan.position_mm[seq[mission] - first]
    path_error = np.hypot(*(pos[mission] - planned).T)
    assert path_error.max() < 1.0  # the sensors' estimate stays on the plan
    assert 0.05 < np.abs(error).max() < 1.0  # the cables lag, a little
    assert drive.telemetry().at_rest and drive.state is DriveState.OPERATION_ENABLED
    np.testing.assert_allclose(drive.telemetry().position_mm, plan.position_mm[-1], atol=0.05)


def test_sequence_numbers_say_which_setpoint_ran(drive: SimulatedDrive, robot) -> None:
    plan = line_plan(robot, (1000.0, 1000.0), (1200.0, 1000.0))
    drive.stream_setpoints(plan.setpoints_mm)
    drive.end_stream()
    seq = stack(run(drive, plan.t_s.size + 10), "sequence")
    np.testing.assert_array_equal(seq[: plan.t_s.size], np.arange(plan.t_s.size))
    assert (seq[plan.t_s.size :] == -1).all()  # then the drive holds the last one


def test_sensors_have_the_configured_noise_and_resolution(robot: RobotConfig) -> None:
    drive = ready_drive(robot, SimulatorConfig(sensor_noise_mm=0.2, sensor_resolution_mm=0.05))
    traces = run(drive, 2000)
    lengths = stack(traces, "cable_length_mm")[:, [0, 3]]
    np.testing.assert_allclose(lengths / 0.05, np.round(lengths / 0.05), atol=1e-6)
    true = np.hypot(*(robot.home_mm - robot.anchors_mm[[0, 3]]).T)
    assert 0.15 < np.std(lengths - true) < 0.25
    pos = stack(traces, "position_mm")
    assert np.abs(pos - robot.home_mm).max() < 2.0


def _cruising(robot: RobotConfig) -> tuple[SimulatedDrive, float]:
    """A drive cruising at 200 mm/s along y = 1000 towards +x; returns it and its decel."""
    drive = ready_drive(robot)
    drive.configure(1000.0, 400.0)
    plan = line_plan(robot, (1000.0, 1000.0), (1700.0, 1000.0))
    drive.stream_setpoints(plan.setpoints_mm)
    run(drive, 1000)  # 0.5 s accelerating, then cruising
    return drive, 400.0


def _stop_profile(traces, robot) -> tuple[np.ndarray, np.ndarray]:
    ref = stack(traces, "reference_position_mm")
    return ref, ref[:, 0]


@pytest.mark.parametrize("stop", ["quick_stop", "halt"])
def test_a_stop_decelerates_along_the_path_within_v2_over_2a(robot, stop) -> None:
    drive, decel = _cruising(robot)
    start = np.array(drive.telemetry().reference_position_mm)
    speed = 200.0
    getattr(drive, stop)()
    traces = run(drive, 1500)
    ref, x = _stop_profile(traces, robot)
    np.testing.assert_allclose(ref[:, 1], 1000.0, atol=1e-6)  # stays on the segment
    travelled = x[-1] - start[0]
    assert travelled == pytest.approx(speed**2 / (2 * decel), abs=0.5)
    accel = np.diff(np.concatenate([[start[0] - speed / 1000, start[0]], x]), 2) * 1000**2
    assert accel.min() >= -decel * (1 + 1e-6) - 1.0  # never harder than the limit
    assert (np.diff(x) >= -1e-9).all()  # never backwards
    expected = (
        DriveState.QUICK_STOP_ACTIVE if stop == "quick_stop" else DriveState.OPERATION_ENABLED
    )
    assert drive.state is expected and drive.telemetry().at_rest
    assert any(text.startswith("stop: at rest after the stop") for text in events(traces))


def test_an_open_stream_that_runs_dry_ends_in_a_quick_stop(robot: RobotConfig) -> None:
    drive, _ = _cruising(robot)
    traces = run(drive, 4000)  # the plan's buffer runs out; no end_stream was sent
    assert drive.state is DriveState.QUICK_STOP_ACTIVE
    assert "setpoint stream lost" in (drive.telemetry().stop_reason or "")
    assert any("ran dry" in text for text in events(traces))


def test_late_setpoints_are_dropped_and_the_motion_carries_on(robot: RobotConfig) -> None:
    drive = ready_drive(robot)
    plan = line_plan(robot, (1000.0, 1000.0), (1600.0, 1000.0))
    sp = plan.setpoints_mm
    drive.stream_setpoints(sp[:1500])
    traces = run(drive, 1550)  # 50 cycles without setpoints, well within the 100 ms timeout
    drive.stream_setpoints(sp[1500:])
    drive.end_stream()
    traces += run(drive, sp.shape[0])
    assert drive.state is DriveState.OPERATION_ENABLED
    pos, ref = stack(traces, "drive_position_mm"), stack(traces, "reference_position_mm")
    assert np.abs(ref[:, 1] - 1000.0).max() < 1e-6
    assert np.abs(pos[:, 1] - 1000.0).max() < 0.05
    np.testing.assert_allclose(pos[-1], plan.position_mm[-1], atol=0.05)


def test_disabling_while_moving_brakes_at_once(robot: RobotConfig) -> None:
    drive, _ = _cruising(robot)
    drive.disable()
    before = drive.telemetry().drive_position_mm
    traces = run(drive, 100)
    assert (stack(traces, "motion") == "brake").all()
    np.testing.assert_allclose(stack(traces, "drive_position_mm"), [before] * 100)


def test_winch_linear_and_cycle_by_cycle_paths_agree(robot: RobotConfig) -> None:
    winch = WinchPair(robot, 1000.0, np.array([1118.0, 1118.0]))
    t = np.arange(1, 201)[:, None] / 1000
    setpoints = 1118.0 + np.hstack([20 * t**2, -30 * t**2])
    linear = winch.respond(setpoints, np.full(2, 1e9), np.full(2, 1e9))
    k_ff, k_p = winch.tuning.feed_forward, winch.tuning.position_gain_1_s
    previous = np.vstack([[1118.0, 1118.0], setpoints[:-1]])
    drive_in = k_ff * (setpoints - previous) * 1000 + k_p * setpoints
    stepped = winch._respond_limited(drive_in, np.full(2, 1e9), np.full(2, 1e9))
    np.testing.assert_allclose(linear.length_mm, stepped.length_mm, atol=1e-9)


def test_winch_limits_bind_and_the_torque_lowers_the_acceleration(robot: RobotConfig) -> None:
    winch = WinchPair(robot, 1000.0, np.array([1118.0, 1118.0]))
    step = np.full((200, 2), 1168.0)  # a 50 mm step: the drive must obey its limits
    response = winch.respond(step, np.full(2, 600.0), np.full(2, 300.0))
    assert np.abs(response.speed_mm_s).max() <= 300.0 + 1e-9
    accel = np.diff(np.vstack([[0.0, 0.0], response.speed_mm_s]), axis=0) * 1000
    assert np.abs(accel).max() <= 600.0 + 1e-6
    limits = winch.accel_limits_mm_s2(np.array([50.0, 340.0]))
    assert limits[0] == robot.cable_accel_max_mm_s2 and limits[1] == 0.0


def test_a_low_control_rate_is_stable(robot: RobotConfig) -> None:
    winch = WinchPair(robot, 10.0, np.array([1118.0, 1118.0]))
    response = winch.respond(np.full((50, 2), 1119.0), np.full(2, 1e9), np.full(2, 1e9))
    np.testing.assert_allclose(response.length_mm[-1], 1119.0, atol=1e-3)


def _time_optimal_paper(robot: RobotConfig, paper_mission):
    profiled = paper_mission.model_copy(update={"profile": ProfileSpec(kind="time_optimal")})
    return plan_mission(profiled, robot)


def _run_from_its_start(
    robot: RobotConfig, plan, config: SimulatorConfig | None = None
) -> tuple[SimulatedDrive, list[str], float]:
    approach = line_plan(robot, (1000.0, 1000.0), tuple(plan.position_mm[0]), 200.0, 200.0)
    drive = ready_drive(robot, config)
    drive.stream_setpoints(approach.setpoints_mm[1:])
    drive.stream_setpoints(plan.setpoints_mm)
    drive.end_stream()
    traces = run(drive, approach.t_s.size + plan.t_s.size + 500)
    return drive, events(traces), float(np.abs(stack(traces, "following_error_mm")).max())


def test_a_time_optimal_plan_leaves_the_servo_room_to_follow(robot, paper_mission) -> None:
    """time_optimal rides the cable limits; the servo overshoots its setpoint's acceleration
    while it catches up, so plans keep servo_accel_headroom of the winch limit free."""
    plan = _time_optimal_paper(robot, paper_mission)
    peak = np.abs(plan.cable_accel_mm_s2[:, 1:3]).max()
    assert peak == pytest.approx(robot.planned_cable_accel_max_mm_s2, rel=1e-3)
    assert peak < robot.cable_accel_max_mm_s2 * 0.91
    drive, said, worst_error_mm = _run_from_its_start(robot, plan)
    assert not [e for e in said if e.startswith("fault")], said
    assert worst_error_mm < 1.0  # the 0.9 feed-forward's lag, never the 5 mm window
    assert drive.state is DriveState.OPERATION_ENABLED


def test_without_the_headroom_the_servo_falls_behind_and_faults(robot, paper_mission) -> None:
    """Why the headroom exists: at the full winch limit the clipped servo loses the setpoint."""
    greedy = robot.model_copy(update={"servo_accel_headroom": 0.0})
    plan = _time_optimal_paper(greedy, paper_mission)
    # A rigid platform, so that only the servo can fault (with sway, riding every limit
    # at once also slackens a cable first).
    drive, said, worst_error_mm = _run_from_its_start(greedy, plan, SimulatorConfig(sway=False))
    assert worst_error_mm > 5.0
    assert any("following error" in e for e in said), said
    assert drive.state is DriveState.FAULT
