"""Cable tensions of the suspended platform, and the static workspace.

The platform is a point mass m under gravity along -y; the passive cables
L1, L4 pull with a constant force F_p each; the driven tensions T2, T3 solve

    T2 u2 + T3 u3 = m (a + g y_hat) - F_p (u1 + u4)

with u_i the unit vector from the platform to anchor P_i.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_core.errors import InputError
from cdpr_core.kinematics import as_points
from cdpr_core.robot import GRAVITY_MM_S2, RobotConfig

Array = NDArray[np.float64]


def tensions_from_geometry(robot: RobotConfig, ux: Array, uy: Array, a_mm_s2: Array) -> Array:
    """T2, T3 as rows (2, N) from unit-vector components ux, uy (4, N) and a_mm_s2 (2, N).

    Where u2 and u3 are parallel (the top edge) the system is singular and the
    tensions are +inf, which every feasibility check refuses.
    """
    m, f_p = robot.platform_mass_kg, robot.passive_force_n
    bx = (m / 1000.0) * a_mm_s2[0] - f_p * (ux[0] + ux[3])
    by = (m / 1000.0) * (a_mm_s2[1] + GRAVITY_MM_S2) - f_p * (uy[0] + uy[3])
    u2x, u2y, u3x, u3y = ux[1], uy[1], ux[2], uy[2]
    det = u2x * u3y - u2y * u3x
    singular = np.abs(det) < 1e-12
    any_singular = bool(singular.any())
    if any_singular:
        det = np.where(singular, 1.0, det)
    out = np.empty((2, det.size))
    np.divide(bx * u3y - by * u3x, det, out=out[0])
    np.divide(u2x * by - u2y * bx, det, out=out[1])
    if any_singular:
        out[:, singular] = np.inf
    return out


def driven_tensions_n(robot: RobotConfig, p_mm: ArrayLike, a_mm_s2: ArrayLike) -> Array:
    """Tensions T2, T3 of the driven cables, N. p_mm, a_mm_s2: (N, 2) -> (N, 2).

    Points on an anchor have no cable direction and are refused.
    """
    p = as_points(p_mm, "p_mm")
    a = np.broadcast_to(as_points(a_mm_s2, "a_mm_s2"), p.shape)
    d = robot.anchors_mm[None, :, :] - p[:, None, :]
    length = np.hypot(d[..., 0], d[..., 1])
    if (length < 1e-9).any():
        raise InputError("a position lies on an anchor: no cable direction", field="p_mm")
    u = d / length[..., None]
    return tensions_from_geometry(robot, u[..., 0].T, u[..., 1].T, a.T).T


def tension_margin_n(robot: RobotConfig, tension_n: Array) -> Array:
    """Distance of both tensions (N, 2) to the nearer end of [min, max], N; negative outside."""
    low = tension_n - robot.tension_min_n
    high = robot.tension_max_n - tension_n
    margin: Array = np.min(np.minimum(low, high), axis=1)
    return margin


def inside_margin(robot: RobotConfig, p_mm: Array) -> NDArray[np.bool_]:
    """True where p (N, 2) keeps the edge margin from every frame side."""
    m = robot.edge_margin_mm
    x, y = p_mm[:, 0], p_mm[:, 1]
    return (x >= m) & (x <= robot.frame_width_mm - m) & (y >= m) & (y <= robot.frame_height_mm - m)


def pose_problems(robot: RobotConfig, x_mm: float, y_mm: float) -> list[str]:
    """Why the platform cannot hold still at (x, y), in words; empty when it can."""
    problems: list[str] = []
    if not (np.isfinite(x_mm) and np.isfinite(y_mm)):
        return ["the position must be finite"]
    w, h, m = robot.frame_width_mm, robot.frame_height_mm, robot.edge_margin_mm
    if not (0 < x_mm < w and 0 < y_mm < h):
        return [f"({x_mm:.1f}, {y_mm:.1f}) mm is outside the {w:g} x {h:g} mm frame"]
    if not inside_margin(robot, np.array([[x_mm, y_mm]]))[0]:
        problems.append(
            f"({x_mm:.1f}, {y_mm:.1f}) mm is within the {m:g} mm keep-out band along the frame edge"
        )
    tensions = driven_tensions_n(robot, [[x_mm, y_mm]], [[0.0, 0.0]])[0]
    for name, value in zip(("T2", "T3"), tensions, strict=True):
        if value < robot.tension_min_n:
            problems.append(
                f"{name} would be {value:.1f} N, below the {robot.tension_min_n:g} N minimum"
            )
        elif value > robot.tension_max_n:
            problems.append(
                f"{name} would be {value:.1f} N, above the {robot.tension_max_n:g} N maximum"
            )
    return problems


@dataclass(frozen=True)
class WorkspaceMap:
    """Static tension margin on a grid of cell centres over the frame.

    x_mm (nx,), y_mm (ny,); tension_n (ny, nx, 2); tension_margin_n (ny, nx),
    negative where a tension is out of range; feasible (ny, nx): the platform
    can hold still there with both tensions in range and the edge margin kept;
    lowest_mode_hz (ny, nx): the lowest in-plane sway frequency at rest there
    (``cdpr_core.sway``), NaN where the stiffness is not positive or infinite.
    """

    x_mm: Array
    y_mm: Array
    tension_n: Array
    tension_margin_n: Array
    feasible: NDArray[np.bool_]
    lowest_mode_hz: Array

    @property
    def feasible_fraction(self) -> float:
        return float(self.feasible.mean())


MAX_MAP_CELLS = 4_000_000


def workspace_map(robot: RobotConfig, resolution_mm: float) -> WorkspaceMap:
    """The static (a = 0) wrench-feasible workspace on a grid of ``resolution_mm`` cells."""
    if not np.isfinite(resolution_mm) or resolution_mm <= 0:
        raise InputError(f"must be a positive number of mm, got {resolution_mm}", "resolution_mm")
    nx = int(np.ceil(robot.frame_width_mm / resolution_mm))
    ny = int(np.ceil(robot.frame_height_mm / resolution_mm))
    if nx * ny > MAX_MAP_CELLS:
        raise InputError(
            f"{resolution_mm} mm gives {nx * ny} cells, more than {MAX_MAP_CELLS}",
            field="resolution_mm",
        )
    x = (np.arange(nx) + 0.5) * robot.frame_width_mm / nx
    y = (np.arange(ny) + 0.5) * robot.frame_height_mm / ny
    grid = np.stack(np.meshgrid(x, y), axis=-1).reshape(-1, 2)
    tension = driven_tensions_n(robot, grid, np.zeros_like(grid))
    margin = tension_margin_n(robot, tension)
    feasible = (margin >= 0) & inside_margin(robot, grid)
    from cdpr_core.sway import natural_frequencies_hz  # sway builds on these statics

    lowest_hz = natural_frequencies_hz(robot, grid)[:, 0]
    return WorkspaceMap(
        x_mm=x,
        y_mm=y,
        tension_n=tension.reshape(ny, nx, 2),
        tension_margin_n=margin.reshape(ny, nx),
        feasible=feasible.reshape(ny, nx),
        lowest_mode_hz=lowest_hz.reshape(ny, nx),
    )
