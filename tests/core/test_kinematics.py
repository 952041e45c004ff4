"""Inverse and forward kinematics: round trips, derivatives, errors."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cdpr_core import (
    AmbiguousPoseWarning,
    InputError,
    KinematicsError,
    RobotConfig,
    cable_accels_mm_s2,
    cable_lengths_mm,
    cable_speeds_mm_s,
    forward_kinematics,
    forward_kinematics_all,
    jacobian,
)

ROBOT = RobotConfig()
PAIRS = [(1, 2), (2, 3), (3, 4), (1, 4), (1, 3), (2, 4)]

# Strictly inside the frame (the workspace); 1 mm off the edges keeps circles crossing.
inside = st.tuples(
    st.floats(1.0, ROBOT.frame_width_mm - 1.0), st.floats(1.0, ROBOT.frame_height_mm - 1.0)
)
vectors = st.tuples(st.floats(-500, 500), st.floats(-500, 500))


def test_lengths_of_known_point() -> None:
    lengths = cable_lengths_mm(ROBOT, [[1000.0, 750.0]])
    assert lengths.shape == (1, 4)
    np.testing.assert_allclose(lengths[0], np.full(4, np.hypot(1000.0, 750.0)))


def test_lengths_are_vectorized_over_samples() -> None:
    p = np.array([[200.0, 1300.0], [1800.0, 1250.0], [1000.0, 700.0]])
    lengths = cable_lengths_mm(ROBOT, p)
    assert lengths.shape == (3, 4)
    np.testing.assert_allclose(lengths[0, 1], np.hypot(200.0, 200.0))  # to P2 = (0, 1500)


@given(st.lists(inside, min_size=1, max_size=20), st.sampled_from(PAIRS))
def test_inverse_then_forward_returns_the_point(points: list[tuple[float, float]], pair) -> None:
    p = np.array(points)
    lengths = cable_lengths_mm(ROBOT, p)[:, [pair[0] - 1, pair[1] - 1]]
    back = forward_kinematics(ROBOT, lengths, cables=pair, previous_mm=p)
    np.testing.assert_allclose(back, p, atol=1e-6)


@given(st.lists(inside, min_size=1, max_size=20))
def test_forward_from_all_four_has_no_residual_for_consistent_lengths(points) -> None:
    p = np.array(points)
    back, residual = forward_kinematics_all(ROBOT, cable_lengths_mm(ROBOT, p))
    np.testing.assert_allclose(back, p, atol=1e-6)
    assert residual.max() < 1e-6


def test_forward_from_all_four_shows_a_slack_cable_in_the_residual() -> None:
    lengths = cable_lengths_mm(ROBOT, [[1000.0, 800.0]])
    lengths[0, 0] += 30.0  # L1 paid out 30 mm too far: slack
    _, residual = forward_kinematics_all(ROBOT, lengths)
    assert residual[0] > 5.0


def test_inconsistent_lengths_raise_naming_the_sample() -> None:
    good = cable_lengths_mm(ROBOT, [[1000.0, 800.0]])[:, 1:3]
    bad = np.vstack([good, [[100.0, 100.0]]])  # 200 mm of cable cannot span a 2000 mm frame
    with pytest.raises(KinematicsError, match=r"inconsistent at 1 sample\(s\) \(first: sample 1"):
        forward_kinematics(ROBOT, bad)


def test_forward_kinematics_never_returns_nan_for_bad_input() -> None:
    with pytest.raises(InputError, match="lengths_mm: must be finite"):
        forward_kinematics(ROBOT, [[np.nan, 1000.0]])
    with pytest.raises(InputError, match="positive"):
        forward_kinematics(ROBOT, [[-5.0, 1000.0]])
    with pytest.raises(InputError, match="cables: must be two different cables"):
        forward_kinematics(ROBOT, [[1000.0, 1000.0]], cables=(2, 2))


def test_diagonal_pair_without_previous_position_says_so() -> None:
    p = np.array([[600.0, 500.0]])
    lengths = cable_lengths_mm(ROBOT, p)[:, [0, 2]]
    with pytest.warns(AmbiguousPoseWarning, match="diagonal pair"):
        forward_kinematics(ROBOT, lengths, cables=(1, 3))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        back = forward_kinematics(ROBOT, lengths, cables=(1, 3), previous_mm=p + 5.0)
    np.testing.assert_allclose(back, p, atol=1e-6)


def _path(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A smooth test path with its analytic velocity and acceleration."""
    p = np.stack([1000 + 400 * np.sin(t), 800 + 300 * np.cos(1.3 * t)], axis=1)
    v = np.stack([400 * np.cos(t), -390 * np.sin(1.3 * t)], axis=1)
    a = np.stack([-400 * np.sin(t), -507 * np.cos(1.3 * t)], axis=1)
    return p, v, a


def test_finite_differences_match_cable_speeds_and_accels() -> None:
    dt = 1e-4
    t = np.arange(0, 5, dt)
    p, v, a = _path(t)
    lengths = cable_lengths_mm(ROBOT, p)
    speeds = cable_speeds_mm_s(ROBOT, p, v)
    accels = cable_accels_mm_s2(ROBOT, p, v, a)
    fd_speed = np.gradient(lengths, dt, axis=0)
    fd_accel = np.gradient(speeds, dt, axis=0)
    np.testing.assert_allclose(fd_speed[2:-2], speeds[2:-2], atol=1e-3)
    np.testing.assert_allclose(fd_accel[2:-2], accels[2:-2], atol=1e-2)


@given(st.lists(inside, min_size=1, max_size=10), vectors)
def test_jacobian_maps_platform_velocity_to_driven_cable_speeds(points, velocity) -> None:
    p = np.array(points)
    v = np.broadcast_to(np.array(velocity), p.shape)
    j = jacobian(ROBOT, p)
    assert j.shape == (len(points), 2, 2)
    np.testing.assert_allclose(
        np.einsum("nij,nj->ni", j, v), cable_speeds_mm_s(ROBOT, p, v)[:, 1:3], atol=1e-9
    )


def test_bad_shapes_name_the_argument() -> None:
    with pytest.raises(InputError, match=r"p_mm: must have shape \(N, 2\)"):
        cable_lengths_mm(ROBOT, np.zeros((3, 3)))
    with pytest.raises(InputError, match="v_mm_s: must be finite"):
        cable_speeds_mm_s(ROBOT, [[1000.0, 800.0]], [[np.inf, 0.0]])
