"""The simulated platform sways on its elastic cables: free vibration at sqrt(eig(K) / m),
decay at the damping ratio, the string pots see it, and a near-rigid rope is rigid."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.drive import SimulatedDrive, SimulatorConfig
from cdpr_core import RobotConfig, driven_tensions_n
from cdpr_core.sway import modes, stiffness_matrix

from ...conftest import MISSIONS
from .conftest import line_plan, ready_drive, run, stack

# Across the compliant frame (3000 x 2000 mm): centre, the soft top centre, low left,
# right and upper left.
SWAY = SimulatorConfig(sway=True)
RIGID = SimulatorConfig(sway=False)
POSES_MM = [(1500, 1000), (1500, 1800), (400, 400), (2600, 900), (600, 1600)]


@pytest.fixture
def compliant() -> RobotConfig:
    return RobotConfig.load(MISSIONS / "robot_compliant.json")


def _at(robot: RobotConfig, pose: tuple[float, float]) -> SimulatedDrive:
    moved = robot.model_copy(update={"home_x_mm": pose[0], "home_y_mm": pose[1]})
    return ready_drive(moved, SWAY)


def _crossing_times_s(t_s: np.ndarray, e: np.ndarray) -> np.ndarray:
    i = np.flatnonzero(np.sign(e[:-1]) != np.sign(e[1:]))
    return t_s[i] - e[i] * (t_s[i + 1] - t_s[i]) / (e[i + 1] - e[i])


@pytest.mark.parametrize("mode", [0, 1])
@pytest.mark.parametrize("pose", POSES_MM)
def test_free_vibration_at_sqrt_eig_k_over_m(
    compliant: RobotConfig, pose: tuple[float, float], mode: int
) -> None:
    drive = _at(compliant, pose)
    eig, vectors = np.linalg.eigh(stiffness_matrix(compliant, pose)[0])
    expected_hz = math.sqrt(eig[mode] / compliant.platform_mass_kg) / (2 * math.pi)
    direction = vectors[:, mode]
    drive.nudge_platform(tuple(0.3 * direction))  # 0.3 mm off, released at rest
    traces = run(drive, 3000)
    t, true = stack(traces, "t_s"), stack(traces, "true_mm")
    e = (true - np.asarray(pose)) @ direction
    crossings = _crossing_times_s(t, e)
    assert crossings.size >= 6
    measured_hz = 1 / (2 * np.mean(np.diff(crossings)))
    assert measured_hz == pytest.approx(expected_hz, rel=0.01)
    # it stays in its mode: nothing moves across it
    other = (true - np.asarray(pose)) @ vectors[:, 1 - mode]
    assert np.abs(other).max() < 1e-3 * 0.3


@pytest.mark.parametrize("pose", POSES_MM[:2])
def test_free_vibration_decays_at_the_damping_ratio(
    compliant: RobotConfig, pose: tuple[float, float]
) -> None:
    drive = _at(compliant, pose)
    m = modes(compliant, [pose])
    direction = m.shapes[0][:, 0]
    drive.nudge_platform(tuple(0.5 * direction))
    traces = run(drive, 6000)
    t, true = stack(traces, "t_s"), stack(traces, "true_mm")
    e = (true - np.asarray(pose)) @ direction
    # peaks of |e| between crossings: log(amplitude) falls at zeta * omega
    crossings = np.flatnonzero(np.sign(e[:-1]) != np.sign(e[1:]))
    peaks = [
        int(a + np.argmax(np.abs(e[a:b])))
        for a, b in zip(crossings[:-1], crossings[1:], strict=True)
    ]
    slope = np.polyfit(t[peaks], np.log(np.abs(e[peaks])), 1)[0]
    zeta = -slope / m.omega_rad_s[0, 0]
    assert zeta == pytest.approx(compliant.sway_damping_ratio, rel=0.02)


def test_the_string_pots_see_the_sway(compliant: RobotConfig) -> None:
    drive = _at(compliant, (1500, 1800))
    drive.nudge_platform((0.0, 0.4))
    traces = run(drive, 1000)
    true, measured = stack(traces, "true_mm"), stack(traces, "position_mm")
    rigid = stack(traces, "drive_position_mm")
    np.testing.assert_allclose(measured, true, atol=1e-6)
    assert np.abs(true - rigid).max() > 0.3  # the winches hold still, the platform sways
    np.testing.assert_allclose(rigid, [[1500, 1800]] * rigid.shape[0], atol=1e-9)


def test_a_stop_leaves_the_platform_swaying(compliant: RobotConfig) -> None:
    robot = compliant.model_copy(update={"home_x_mm": 900.0, "home_y_mm": 1000.0})
    plan = line_plan(robot, (900.0, 1000.0), (1500.0, 1550.0), 200.0, 200.0)
    drive = ready_drive(robot, SWAY)
    drive.stream_setpoints(plan.setpoints_mm)
    drive.end_stream()
    traces = run(drive, plan.t_s.size + 2000)
    t, true = stack(traces, "t_s"), stack(traces, "true_mm")
    rigid = stack(traces, "drive_position_mm")
    after = t > plan.duration_s + 0.2  # the winches have arrived and hold
    sway = np.hypot(*(true[after] - rigid[after]).T)
    assert sway.max() > 0.01  # mm: a residual the rigid model never had
    assert sway[-200:].max() < sway.max()  # and it dies out


def test_a_near_rigid_rope_reproduces_the_rigid_drive(robot: RobotConfig) -> None:
    rigid_robot = robot.model_copy(update={"cable_axial_stiffness_n": 1e12})
    plan = line_plan(rigid_robot, (1000.0, 1000.0), (1400.0, 1200.0))
    drive = ready_drive(rigid_robot, SWAY)
    drive.stream_setpoints(plan.setpoints_mm)
    drive.end_stream()
    traces = run(drive, plan.t_s.size + 300)
    true, rigid = stack(traces, "true_mm"), stack(traces, "drive_position_mm")
    np.testing.assert_allclose(true, rigid, atol=1e-6)  # nanometres
    np.testing.assert_allclose(stack(traces, "position_mm"), rigid, atol=1e-6)
    # the tensions are the rigid statics of the winches' motion
    hist = np.vstack([[rigid[0], rigid[0]], rigid])
    accel = (hist[2:] - 2 * hist[1:-1] + hist[:-2]) * 1000.0**2
    expected = driven_tensions_n(rigid_robot, rigid, accel)
    np.testing.assert_allclose(stack(traces, "tension_n")[1:], expected[1:], atol=1e-3)


def test_nudge_refuses_bad_numbers_and_a_rigid_platform(robot: RobotConfig) -> None:
    with pytest.raises(ValueError, match="finite"):
        ready_drive(robot, SWAY).nudge_platform((float("nan"), 0.0))
    with pytest.raises(ValueError, match="rigid"):
        ready_drive(robot, RIGID).nudge_platform((0.1, 0.0))


def test_sway_is_on_by_default() -> None:
    assert SimulatorConfig().sway


def test_without_sway_the_true_pose_is_the_rigid_one(robot: RobotConfig) -> None:
    plan = line_plan(robot, (1000.0, 1000.0), (1400.0, 1200.0))
    drive = ready_drive(robot, RIGID)
    drive.stream_setpoints(plan.setpoints_mm)
    traces = run(drive, plan.t_s.size)
    np.testing.assert_array_equal(stack(traces, "true_mm"), stack(traces, "drive_position_mm"))
