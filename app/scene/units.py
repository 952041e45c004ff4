"""The one place where wall millimetres become viser scene units, and clicks become points.

The wall is the plane z = 0 with x to the right and y up (the robot's frame, KINEMATICS.md);
the scene uses the same axes with ``+y`` up, in metres: one scene unit is ``MM_PER_UNIT`` mm.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from app.scene.errors import SceneError

Array = NDArray[np.float64]

MM_PER_UNIT = 1000.0


class ClickError(SceneError):
    """A click that does not name a point on the wall, in words."""


def to_scene(p_mm: ArrayLike, z_mm: float = 0.0) -> Array:
    """Wall points (N, 2) mm, or one point (2,), to scene points (N, 3) or (3,), at height z_mm."""
    p = np.asarray(p_mm, dtype=np.float64)
    single = p.ndim == 1
    p2 = np.atleast_2d(p)
    out = np.empty((p2.shape[0], 3))
    out[:, :2] = p2 / MM_PER_UNIT
    out[:, 2] = z_mm / MM_PER_UNIT
    return out[0] if single else out


def length_to_scene(length_mm: float) -> float:
    """A length in mm as scene units."""
    return length_mm / MM_PER_UNIT


def from_scene(p_units: ArrayLike) -> Array:
    """Scene points (N, 3) or (3,) to wall points (N, 2) or (2,) mm (z is dropped)."""
    p = np.asarray(p_units, dtype=np.float64)
    return p[..., :2] * MM_PER_UNIT


def _vector3(value: ArrayLike, name: str) -> Array:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (3,):
        raise ClickError(f"the click's {name} must be 3 numbers, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ClickError(f"the click's {name} is not finite: {arr.tolist()}")
    return arr


def wall_point_mm(ray_origin: ArrayLike, ray_direction: ArrayLike) -> tuple[float, float]:
    """Where a pointer ray (scene units) meets the wall plane z = 0, as (x_mm, y_mm).

    p = o + t d with t = -o_z / d_z. A ray parallel to the wall, or one that meets the
    plane behind the camera (t < 0), names no point on the wall and raises ClickError.
    """
    origin = _vector3(ray_origin, "ray origin")
    direction = _vector3(ray_direction, "ray direction")
    norm = float(np.linalg.norm(direction))
    if norm == 0.0:
        raise ClickError("the click's ray has no direction")
    direction = direction / norm
    if abs(direction[2]) < 1e-9:
        raise ClickError("the view is edge-on to the wall: the click's ray never meets it")
    t = -origin[2] / direction[2]
    if t < 0:
        raise ClickError("the wall is behind the camera: turn the view towards the wall")
    hit = origin + t * direction
    x_mm, y_mm = (float(v) * MM_PER_UNIT for v in hit[:2])
    if not (math.isfinite(x_mm) and math.isfinite(y_mm)):
        raise ClickError("the click's ray meets the wall too far away to be a point on it")
    return x_mm, y_mm
