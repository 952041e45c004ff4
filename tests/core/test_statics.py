"""Driven tensions, the force balance, the static workspace and pose explanations."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cdpr_core import (
    GRAVITY_MM_S2,
    InputError,
    RobotConfig,
    cable_unit_vectors,
    driven_tensions_n,
    pose_problems,
    workspace_map,
)

ROBOT = RobotConfig()
margin = ROBOT.edge_margin_mm
inside = st.tuples(
    st.floats(margin, ROBOT.frame_width_mm - margin),
    st.floats(margin, ROBOT.frame_height_mm - margin),
)
accel = st.tuples(st.floats(-2000, 2000), st.floats(-2000, 2000))


@given(st.lists(inside, min_size=1, max_size=20), accel)
def test_tensions_satisfy_the_force_balance(points, a) -> None:
    p = np.array(points)
    a_mm_s2 = np.broadcast_to(np.array(a), p.shape)
    tension = driven_tensions_n(ROBOT, p, a_mm_s2)
    u = cable_unit_vectors(ROBOT, p)
    force = (
        tension[:, 0, None] * u[:, 1]
        + tension[:, 1, None] * u[:, 2]
        + ROBOT.passive_force_n * (u[:, 0] + u[:, 3])
        - ROBOT.platform_mass_kg * np.array([0.0, GRAVITY_MM_S2 / 1000.0])
    )
    np.testing.assert_allclose(force, ROBOT.platform_mass_kg * a_mm_s2 / 1000.0, atol=1e-9)


def test_symmetric_pose_has_equal_tensions() -> None:
    t = driven_tensions_n(ROBOT, [[1000.0, 900.0]], [[0.0, 0.0]])[0]
    assert t[0] == pytest.approx(t[1])
    assert t[0] > 0


def test_accelerating_up_pulls_harder() -> None:
    rest = driven_tensions_n(ROBOT, [[1000.0, 900.0]], [[0.0, 0.0]])
    up = driven_tensions_n(ROBOT, [[1000.0, 900.0]], [[0.0, 1000.0]])
    assert (up > rest).all()


def test_position_on_an_anchor_is_refused() -> None:
    with pytest.raises(InputError, match="p_mm: a position lies on an anchor"):
        driven_tensions_n(ROBOT, [[0.0, 0.0]], [[0.0, 0.0]])


def test_workspace_map_marks_the_frame_margin_and_tension_limits() -> None:
    wmap = workspace_map(ROBOT, 50.0)
    assert wmap.tension_margin_n.shape == (wmap.y_mm.size, wmap.x_mm.size)
    assert wmap.tension_n.shape == (wmap.y_mm.size, wmap.x_mm.size, 2)
    # Cells in the edge band are infeasible even where the tensions would be fine.
    assert not wmap.feasible[:, wmap.x_mm < margin].any()
    # Mid-span under the top edge the driven cables are nearly horizontal: tensions blow up.
    middle = np.abs(wmap.x_mm - 1000).argmin()
    assert wmap.tension_margin_n[np.argmax(wmap.y_mm), middle] < 0
    # The centre of the frame is feasible.
    centre = (np.abs(wmap.y_mm - 800).argmin(), middle)
    assert wmap.feasible[centre]
    assert 0.3 < wmap.feasible_fraction < 0.9


def test_workspace_map_rejects_bad_resolution() -> None:
    with pytest.raises(InputError, match="resolution_mm: must be a positive number"):
        workspace_map(ROBOT, 0.0)
    with pytest.raises(InputError, match="resolution_mm: .* more than"):
        workspace_map(ROBOT, 0.1)


def test_pose_problems_explain_in_words() -> None:
    assert pose_problems(ROBOT, 1000.0, 800.0) == []
    near_top = pose_problems(ROBOT, 1000.0, 1450.0)
    assert any("keep-out band" in p for p in near_top)
    assert any(p.startswith("T2 would be") and "above the 200 N maximum" in p for p in near_top)
    assert pose_problems(ROBOT, 2500.0, 800.0) == [
        "(2500.0, 800.0) mm is outside the 2000 x 1500 mm frame"
    ]


def test_pose_problems_name_a_slack_cable() -> None:
    light = RobotConfig(platform_mass_kg=1.0, tension_min_n=8.0)
    problems = pose_problems(light, 250.0, 400.0)
    assert any(p.startswith("T3 would be") and "below the 8 N minimum" in p for p in problems)
