"""Clicks become wall points: the pointer ray meets the plane z = 0."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from app.scene.units import MM_PER_UNIT, ClickError, from_scene, to_scene, wall_point_mm


def test_mm_and_scene_units_round_trip() -> None:
    p = np.array([[200.0, 1300.0], [1800.0, 700.0]])
    scene = to_scene(p, z_mm=5.0)
    assert scene.shape == (2, 3)
    assert scene[0].tolist() == pytest.approx([0.2, 1.3, 0.005])
    assert from_scene(scene) == pytest.approx(p)
    assert to_scene([1000.0, 500.0]).shape == (3,)


def test_a_straight_ray_meets_the_wall_where_it_points() -> None:
    assert wall_point_mm((1.0, 0.75, 2.5), (0.0, 0.0, -1.0)) == pytest.approx((1000.0, 750.0))


@given(
    target=st.tuples(st.floats(0, 2000), st.floats(0, 1500)),
    eye=st.tuples(st.floats(-3, 5), st.floats(-3, 5), st.floats(0.2, 10)),
    length=st.floats(0.1, 100),
)
def test_any_ray_towards_a_wall_point_finds_it(
    target: tuple[float, float], eye: tuple[float, float, float], length: float
) -> None:
    goal = np.array([target[0] / MM_PER_UNIT, target[1] / MM_PER_UNIT, 0.0])
    origin = np.array(eye)
    direction = (goal - origin) * length  # any length: only the direction counts
    x_mm, y_mm = wall_point_mm(origin, direction)
    assert math.hypot(x_mm - target[0], y_mm - target[1]) < 1e-6


@pytest.mark.parametrize(
    ("origin", "direction", "words"),
    [
        ((1.0, 1.0, 2.0), (1.0, 0.0, 0.0), "edge-on"),
        ((1.0, 1.0, 2.0), (0.0, 0.0, 1.0), "behind the camera"),
        ((1.0, 1.0, 2.0), (0.0, 0.0, 0.0), "no direction"),
        ((math.nan, 1.0, 2.0), (0.0, 0.0, -1.0), "not finite"),
        ((1.0, 1.0, 2.0), (0.0, math.inf, -1.0), "not finite"),
        ((1.0, 1.0), (0.0, 0.0, -1.0), "3 numbers"),
    ],
)
def test_rays_that_name_no_wall_point_are_refused_in_words(
    origin: tuple[float, ...], direction: tuple[float, ...], words: str
) -> None:
    with pytest.raises(ClickError, match=words):
        wall_point_mm(origin, direction)
