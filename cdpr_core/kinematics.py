"""Inverse and forward kinematics of the planar four-cable robot.

Every function is vectorized over a leading sample axis: positions are
ndarrays of shape (N, 2) in mm, cable quantities of shape (N, 4) ordered
L1, L2, L3, L4. Formulas: ``../shared/spec/KINEMATICS.md`` (the paper's
equations 1-9 with their errata corrected).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_core.errors import InputError, KinematicsError
from cdpr_core.robot import RobotConfig

Array = NDArray[np.float64]

DRIVEN = (1, 2)  # zero-based columns of L2, L3
PASSIVE = (0, 3)  # zero-based columns of L1, L4
_DIAGONAL_PAIRS = {frozenset((1, 3)), frozenset((2, 4))}


class AmbiguousPoseWarning(UserWarning):
    """A diagonal cable pair was solved without a previous position to choose by."""


def as_points(value: ArrayLike, name: str) -> Array:
    """Validate an array of 2-vectors: shape (N, 2) or (2,), finite; returns (N, 2)."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"must have shape (N, 2), got {np.shape(value)}", field=name)
    if not np.isfinite(arr).all():
        raise InputError("must be finite (NaN or infinity found)", field=name)
    return arr


def _offsets(robot: RobotConfig, p_mm: Array) -> tuple[Array, Array]:
    """d = p - P_i, shape (N, 4, 2), and L_i = |d|, shape (N, 4)."""
    d = p_mm[:, None, :] - robot.anchors_mm[None, :, :]
    return d, np.hypot(d[..., 0], d[..., 1])


def cable_lengths_mm(robot: RobotConfig, p_mm: ArrayLike) -> Array:
    """Cable lengths L_i = |p - P_i|. p_mm: (N, 2) mm -> (N, 4) mm."""
    return _offsets(robot, as_points(p_mm, "p_mm"))[1]


def cable_unit_vectors(robot: RobotConfig, p_mm: ArrayLike) -> Array:
    """Unit vectors u_i = (P_i - p) / L_i from the platform towards each anchor, (N, 4, 2)."""
    d, length = _offsets(robot, as_points(p_mm, "p_mm"))
    return -d / length[..., None]


def cable_speeds_mm_s(robot: RobotConfig, p_mm: ArrayLike, v_mm_s: ArrayLike) -> Array:
    """dL_i/dt = (p - P_i) . v / L_i. p_mm, v_mm_s: (N, 2) -> (N, 4) mm/s."""
    p = as_points(p_mm, "p_mm")
    v = as_points(v_mm_s, "v_mm_s")
    d, length = _offsets(robot, p)
    return _dot(d, v) / length


def cable_accels_mm_s2(
    robot: RobotConfig, p_mm: ArrayLike, v_mm_s: ArrayLike, a_mm_s2: ArrayLike
) -> Array:
    """d2L_i/dt2 = (|v|^2 + (p - P_i) . a) / L_i - ((p - P_i) . v)^2 / L_i^3, (N, 4) mm/s^2."""
    p = as_points(p_mm, "p_mm")
    v = as_points(v_mm_s, "v_mm_s")
    a = as_points(a_mm_s2, "a_mm_s2")
    d, length = _offsets(robot, p)
    return _accels(d, length, v, a)


def _dot(d: Array, w: Array) -> Array:
    """Row-wise (p - P_i) . w for d (N, 4, 2) and w (N, 2) -> (N, 4)."""
    return d[..., 0] * w[:, 0, None] + d[..., 1] * w[:, 1, None]


def _accels(d: Array, length: Array, v: Array, a: Array) -> Array:
    dv = _dot(d, v)
    v2 = (v[:, 0] ** 2 + v[:, 1] ** 2)[:, None]
    return (v2 + _dot(d, a)) / length - dv**2 / length**3


def cable_state(
    robot: RobotConfig, x_mm: Array, y_mm: Array, v_mm_s: Array, a_mm_s2: Array
) -> tuple[Array, Array, Array, Array, Array]:
    """Cable lengths, speeds, accelerations and unit vectors u_x, u_y, each (4, N).

    Inputs are rows: x_mm, y_mm (N,), v_mm_s and a_mm_s2 (2, N). No validation:
    the planner calls it on tens of thousands of samples that it built itself.
    The anchors sit on a rectangle, so p - P_i has only two distinct x rows
    (x, x - W) and two y rows (y, y - H); products are formed once per row and
    combined per cable, and everything is written into one preallocated block,
    because fresh temporaries cost more than the arithmetic here.
    """
    n = x_mm.size
    dx = np.empty((2, n))
    dy = np.empty((2, n))
    dx[0], dy[0] = x_mm, y_mm
    np.subtract(x_mm, robot.frame_width_mm, out=dx[1])
    np.subtract(y_mm, robot.frame_height_mm, out=dy[1])
    dx2, dy2 = dx * dx, dy * dy
    dxv, dyv = dx * v_mm_s[0], dy * v_mm_s[1]
    dxa, dya = dx * a_mm_s2[0], dy * a_mm_s2[1]
    v2 = v_mm_s[0] ** 2 + v_mm_s[1] ** 2
    length, speed, accel, ux, uy = np.empty((5, 4, n))
    inv = np.empty(n)
    for i, (xi, yi) in enumerate(_ANCHOR_ROWS):  # four cables, each a whole-row operation
        np.sqrt(np.add(dx2[xi], dy2[yi], out=length[i]), out=length[i])
        np.divide(1.0, length[i], out=inv)
        np.multiply(np.add(dxv[xi], dyv[yi], out=speed[i]), inv, out=speed[i])
        np.add(dxa[xi], dya[yi], out=accel[i])
        accel[i] += v2
        accel[i] -= speed[i] * speed[i]
        accel[i] *= inv
        np.negative(inv, out=inv)  # u = (P_i - p) / L_i
        np.multiply(dx[xi], inv, out=ux[i])
        np.multiply(dy[yi], inv, out=uy[i])
    return length, speed, accel, ux, uy


# Which x row (0: x, 1: x - W) and y row (0: y, 1: y - H) each anchor P1..P4 uses.
_ANCHOR_ROWS = ((0, 0), (0, 1), (1, 1), (1, 0))


def jacobian(robot: RobotConfig, p_mm: ArrayLike) -> Array:
    """Jacobian of the driven pair: rows (p - P_i)^T / L_i for L2, L3, shape (N, 2, 2).

    dL/dt of (L2, L3) = J @ v.
    """
    d, length = _offsets(robot, as_points(p_mm, "p_mm"))
    rows = list(DRIVEN)
    return d[:, rows, :] / length[:, rows, None]


def _check_lengths(lengths: Array, width: int, name: str) -> None:
    if lengths.ndim != 2 or lengths.shape[1] != width:
        raise InputError(f"must have shape (N, {width}), got {lengths.shape}", field=name)
    if not np.isfinite(lengths).all():
        raise InputError("must be finite (NaN or infinity found)", field=name)
    if (lengths <= 0).any():
        raise InputError("every cable length must be positive", field=name)


def _inside_score(robot: RobotConfig, p: Array) -> Array:
    """Signed distance into the frame rectangle (positive inside), per row of p (..., 2)."""
    w, h = robot.frame_width_mm, robot.frame_height_mm
    x, y = p[..., 0], p[..., 1]
    return np.minimum(np.minimum(x, w - x), np.minimum(y, h - y))


def _intersections(
    robot: RobotConfig, lengths: Array, cables: tuple[int, int]
) -> tuple[Array, Array, Array]:
    """Both circle intersections (N, 2) each and h^2 (N,) for cables (1-based)."""
    anchors = robot.anchors_mm
    ca, cb = anchors[cables[0] - 1], anchors[cables[1] - 1]
    la, lb = lengths[:, 0], lengths[:, 1]
    dist = float(np.hypot(*(cb - ca)))
    e = (cb - ca) / dist
    n = np.array([-e[1], e[0]])
    q = (la**2 - lb**2 + dist**2) / (2 * dist)
    h2 = la**2 - q**2
    # Tangent circles give h2 a hair below zero from rounding: treat as touching.
    tol = 1e-9 * np.maximum(la, lb) ** 2
    h = np.sqrt(np.where((h2 < 0) & (h2 > -tol), 0.0, np.maximum(h2, 0.0)))
    base = ca + q[:, None] * e
    return base + h[:, None] * n, base - h[:, None] * n, h2


def forward_kinematics(
    robot: RobotConfig,
    lengths_mm: ArrayLike,
    cables: Sequence[int] = (2, 3),
    previous_mm: ArrayLike | None = None,
) -> Array:
    """Platform position from two cable lengths: (N, 2) lengths -> (N, 2) mm.

    ``cables`` names the pair, 1-based (default L2, L3). Of the two circle
    intersections the one inside the frame is kept; for the diagonal pairs
    (L1, L3) and (L2, L4), where both can be inside, the one nearer
    ``previous_mm`` (N, 2) is kept, and without it the one nearer the frame's
    centre, with an AmbiguousPoseWarning. Lengths whose circles do not meet
    raise KinematicsError naming the samples.
    """
    pair = tuple(int(c) for c in cables)
    if len(pair) != 2 or pair[0] == pair[1] or not all(1 <= c <= 4 for c in pair):
        raise InputError(f"must be two different cables out of 1..4, got {cables}", field="cables")
    lengths = np.asarray(lengths_mm, dtype=np.float64)
    if lengths.ndim == 1:
        lengths = lengths[None, :]
    _check_lengths(lengths, 2, "lengths_mm")
    first, second, h2 = _intersections(robot, lengths, (pair[0], pair[1]))
    tol = 1e-9 * np.max(lengths, axis=1) ** 2
    bad = np.flatnonzero(h2 < -tol)
    if bad.size:
        raise KinematicsError(
            f"cable lengths L{pair[0]}, L{pair[1]} are inconsistent at {bad.size} sample(s) "
            f"(first: sample {bad[0]}, lengths {lengths[bad[0]].tolist()} mm): "
            "the two circles do not meet",
            samples=bad.tolist(),
        )
    score_1 = _inside_score(robot, first)
    score_2 = _inside_score(robot, second)
    if frozenset(pair) in _DIAGONAL_PAIRS:
        both_inside = (score_1 > 0) & (score_2 > 0)
        if previous_mm is None:
            if both_inside.any():
                warnings.warn(
                    f"L{pair[0]}, L{pair[1]} is a diagonal pair: both solutions lie inside "
                    f"the frame at {int(both_inside.sum())} sample(s) and no previous "
                    "position was given; the one nearer the frame centre was kept",
                    AmbiguousPoseWarning,
                    stacklevel=2,
                )
            ref = np.broadcast_to(
                [robot.frame_width_mm / 2, robot.frame_height_mm / 2], first.shape
            )
        else:
            ref = as_points(previous_mm, "previous_mm")
            ref = np.broadcast_to(ref, first.shape)
        nearer_first = np.hypot(*(first - ref).T) <= np.hypot(*(second - ref).T)
        pick_first = np.where(both_inside, nearer_first, score_1 >= score_2)
    else:
        pick_first = score_1 >= score_2
    result = np.where(pick_first[:, None], first, second)
    outside = np.flatnonzero(_inside_score(robot, result) < -1e-6 * robot.frame_width_mm)
    if outside.size:
        raise KinematicsError(
            f"cable lengths L{pair[0]}, L{pair[1]} put the platform outside the frame at "
            f"{outside.size} sample(s) (first: sample {outside[0]})",
            samples=outside.tolist(),
        )
    return result


def forward_kinematics_all(
    robot: RobotConfig, lengths_mm: ArrayLike, iterations: int = 8
) -> tuple[Array, Array]:
    """Least-squares position from all four lengths: (N, 4) -> ((N, 2) mm, (N,) mm).

    Gauss-Newton from the L2, L3 solution. The second value is the RMS
    residual of the four cable lengths: near zero when the cables agree, large
    when a cable is slack or a sensor is faulty.
    """
    lengths = np.asarray(lengths_mm, dtype=np.float64)
    if lengths.ndim == 1:
        lengths = lengths[None, :]
    _check_lengths(lengths, 4, "lengths_mm")
    first, second, _ = _intersections(robot, lengths[:, [1, 2]], (2, 3))
    # Start on the frame side of the top edge even where L2, L3 alone disagree.
    p = np.where((first[:, 1] <= second[:, 1])[:, None], first, second)
    p = np.clip(p, 1e-3, [robot.frame_width_mm - 1e-3, robot.frame_height_mm - 1e-3])
    anchors = robot.anchors_mm
    for _ in range(iterations):  # fixed small count; each step is vectorized over samples
        d = p[:, None, :] - anchors[None]
        dist = np.hypot(d[..., 0], d[..., 1])
        r = dist - lengths
        jac = d / dist[..., None]
        jtj = np.einsum("nki,nkj->nij", jac, jac)
        jtr = np.einsum("nki,nk->ni", jac, r)
        p = p - np.linalg.solve(jtj, jtr[..., None])[..., 0]
    d = p[:, None, :] - anchors[None]
    r = np.hypot(d[..., 0], d[..., 1]) - lengths
    return p, np.sqrt(np.mean(r**2, axis=1))
