"""Stiffness and natural frequencies of the platform on elastic cables; the robot file's
stiffness and damping refused in words when they cannot be."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from cdpr_core import RobotConfig, workspace_map
from cdpr_core.sway import lowest_mode_problem, modes, natural_frequencies_hz, stiffness_matrix

from ..conftest import MISSIONS

PAPER_STOPS_MM = [[1800, 1250], [400, 1150], [1000, 700], [200, 700], [200, 1300]]
TOP_CENTRE_MM = [1000, 1300]


def test_spec_figures_at_the_paper_stops(robot: RobotConfig) -> None:
    # INSPECTION.md: EA 1.5e5 N gives 8.6 Hz at the top centre and 17-24 Hz at the stops;
    # EA 2e4 N gives 3.3 Hz and 6-9 Hz.
    steel = natural_frequencies_hz(robot, [TOP_CENTRE_MM, *PAPER_STOPS_MM])[:, 0]
    assert steel[0] == pytest.approx(8.6, abs=0.1)
    assert steel[1:].min() >= 17 and steel[1:].max() <= 24.5
    soft = robot.model_copy(update={"cable_axial_stiffness_n": 2e4})
    polymer = natural_frequencies_hz(soft, [TOP_CENTRE_MM, *PAPER_STOPS_MM])[:, 0]
    assert polymer[0] == pytest.approx(3.3, abs=0.1)
    assert polymer[1:].min() >= 6 and polymer[1:].max() <= 9


def test_top_centre_is_soft_vertically(robot: RobotConfig) -> None:
    m = modes(robot, TOP_CENTRE_MM)
    lowest_direction = m.shapes[0][:, 0]
    assert abs(lowest_direction[1]) > 0.99  # the driven cables nearly collinear: y is soft


def test_stiffness_by_hand_at_the_centre(robot: RobotConfig) -> None:
    # At the frame's centre by symmetry every cable is at the same angle; K_ij from the
    # formula written out term by term.
    w, h = robot.frame_width_mm, robot.frame_height_mm
    p = np.array([w / 2, h / 2])
    anchors = robot.anchors_mm
    from cdpr_core import driven_tensions_n

    t23 = driven_tensions_n(robot, p, [0, 0])[0]
    tensions = [robot.passive_force_n, t23[0], t23[1], robot.passive_force_n]
    expected = np.zeros((2, 2))
    for i in range(4):
        d = (anchors[i] - p) / 1000.0
        length = float(np.hypot(*d))
        u = d / length
        if i in (1, 2):
            expected += robot.cable_axial_stiffness_n / length * np.outer(u, u)
        expected += tensions[i] / length * (np.eye(2) - np.outer(u, u))
    np.testing.assert_allclose(stiffness_matrix(robot, p)[0], expected, rtol=1e-12, atol=1e-6)


@given(st.floats(150, 1850), st.floats(150, 1350))
def test_symmetric_positive_and_vectorized(x: float, y: float) -> None:
    robot = RobotConfig.load(MISSIONS / "robot.json")
    k = stiffness_matrix(robot, [[x, y], [1000, 1000]])
    assert k.shape == (2, 2, 2)
    np.testing.assert_allclose(k[0], k[0].T, rtol=1e-12)
    f = natural_frequencies_hz(robot, [[x, y], [1000, 1000]])
    assert (f[:, 0] <= f[:, 1]).all()
    alone = natural_frequencies_hz(robot, [x, y])
    np.testing.assert_allclose(f[0], alone[0], rtol=1e-12)
    # f = sqrt(eig(K) / m) / 2 pi, by definition
    eig = np.linalg.eigvalsh(k[0])
    np.testing.assert_allclose(f[0], np.sqrt(eig / robot.platform_mass_kg) / (2 * np.pi), rtol=1e-9)


def test_stiffer_rope_higher_frequency(robot: RobotConfig) -> None:
    soft = robot.model_copy(update={"cable_axial_stiffness_n": 2e4})
    assert (
        natural_frequencies_hz(soft, PAPER_STOPS_MM) < natural_frequencies_hz(robot, PAPER_STOPS_MM)
    ).all()


def test_workspace_map_has_the_lowest_mode(robot: RobotConfig) -> None:
    area = workspace_map(robot, 50)
    assert area.lowest_mode_hz.shape == area.tension_margin_n.shape
    inside = area.lowest_mode_hz[area.feasible]
    assert np.isfinite(inside).all() and inside.min() > 1
    j = int(np.argmin(np.abs(area.x_mm - 1000)))
    i = int(np.argmin(np.abs(area.y_mm - 1300)))
    assert area.lowest_mode_hz[i, j] == pytest.approx(
        natural_frequencies_hz(robot, [area.x_mm[j], area.y_mm[i]])[0, 0]
    )


def test_a_singular_or_slack_pose_has_no_mode(robot: RobotConfig) -> None:
    # On the top edge the statics are singular. Above the frame the driven cables would
    # have to push (negative tensions): with a rope of almost no EA the negative geometric
    # stiffness wins and K has no positive lowest eigenvalue.
    problems = lowest_mode_problem(robot, [[1000, 1500], [1000, 1000]])
    assert "singular" in problems[0] and "no vibration mode" in problems[0]
    assert problems[1] == ""
    floppy = robot.model_copy(update={"cable_axial_stiffness_n": 1e-3})
    (above,) = lowest_mode_problem(floppy, [[1000, 3000]])
    assert "near-singular" in above and "no vibration mode" in above


@pytest.mark.parametrize("value", [0.0, -1.0, -1.5e5])
def test_zero_or_negative_stiffness_refused(robot: RobotConfig, value: float) -> None:
    with pytest.raises(ValidationError, match="cable_axial_stiffness_n") as info:
        RobotConfig.model_validate({**robot.model_dump(), "cable_axial_stiffness_n": value})
    assert "cannot hold the platform" in str(info.value)


@pytest.mark.parametrize(
    ("value", "words"),
    [(0.0, "sway for ever"), (-0.01, "sway for ever"), (1.0, "underdamped"), (2.5, "underdamped")],
)
def test_damping_outside_zero_one_refused(robot: RobotConfig, value: float, words: str) -> None:
    with pytest.raises(ValidationError, match="sway_damping_ratio") as info:
        RobotConfig.model_validate({**robot.model_dump(), "sway_damping_ratio": value})
    assert words in str(info.value)


def test_robot_files_carry_and_source_the_stiffness() -> None:
    default = RobotConfig.load(MISSIONS / "robot.json")
    compliant = RobotConfig.load(MISSIONS / "robot_compliant.json")
    assert default.cable_axial_stiffness_n == 1.5e5 and "steel wire rope" in default.notes
    assert compliant.cable_axial_stiffness_n == 2e4 and "polyester" in compliant.notes
    assert compliant.frame_width_mm > default.frame_width_mm
    assert compliant.camera.exposure_ms > default.camera.exposure_ms
