"""The exposure render: the wall as seen through the camera over a set of poses.

Pixel (row, col), integers at pixel centres, seen from the platform at frame (x, y)
looks at the wall point

    u = frame_origin_u_mm + x + (col - width_px / 2) * mm_per_px
    e = frame_origin_elevation_mm + y - (row - height_px / 2) * mm_per_px

(the inverse of ``cdpr_core.camera``'s projection, through the plant's station).

An exposure is the time average of the image over the poses it is given (samples of
the platform's path, equally spaced in time from the start of the exposure to its
end, averaged by the trapezoid rule). The wall is a sum of separable terms
(``app.camera.wall``), so each pose's tubes, fins, welds and streaks are rendered
*exactly* by evaluating its rows and columns, and the average of all poses is one
matrix product: poses that share a y (or an x) share their rows (columns), so a
capture at rest costs one pose. The deposits' blotches are drawn at the mean pose.
Features (defects, marks) are drawn once in small patches and moved to each pose by
a bilinear sub-pixel shift, over the wall rendered exactly at that pose.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from app.camera.defects import DEFAULT_DEFECTS_FILE, WallDefects
from app.camera.features import Feature, defect_feature, mark
from app.camera.wall import (
    STREAK_OCTAVE,
    TEXTURE_OCTAVES,
    WallLook,
    interpolation_matrix,
    node_range,
)
from cdpr_core import CameraSpec, InputError, Plant

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]

FULL_SCALE_DN = 255.0
# 10 s of exposure at 1 kHz: more poses than that is a caller's mistake, not a picture.
MAX_POSES = 10_000


@dataclass(frozen=True)
class WallScene:
    """What the camera can see: the station's wall, its welds, defects and marks."""

    plant: Plant
    look: WallLook
    features: tuple[Feature, ...] = ()
    # Parallel to the first len(defect_ids) features: the ground truth's ids.
    defect_ids: tuple[str, ...] = field(default=())
    truth: WallDefects | None = None  # what the scene was made of, to remake it elsewhere

    @classmethod
    def from_truth(cls, plant: Plant, truth: WallDefects) -> WallScene:
        """The scene of the wall the frame stands on (defects of other walls are not seen)."""
        wall = plant.station_wall
        defects, welds = truth.on_wall(wall.name)
        features = []
        for index, defect in enumerate(truth.defects):
            if defect.wall != wall.name:
                continue
            axis_u = float(wall.tube_axis_u_mm(defect.tube, f"defects.{index}.tube"))
            features.append(defect_feature(defect, axis_u + defect.across_mm, truth.seed, index))
        return cls(
            plant=plant,
            look=WallLook(wall, tuple(welds), truth.seed),
            features=tuple(features),
            defect_ids=tuple(d.id for d in defects),
            truth=truth,
        )

    def at(self, plant: Plant) -> WallScene:
        """This scene with the frame where ``plant`` says it stands now (a station move,
        perhaps to another wall): the same scene when nothing moved."""
        if plant == self.plant:
            return self
        if self.truth is None:
            return replace(self, plant=plant)
        return WallScene.from_truth(plant, self.truth)

    @classmethod
    def load(cls, plant: Plant, path: str | os.PathLike[str] = DEFAULT_DEFECTS_FILE) -> WallScene:
        """The scene of a ground-truth file, checked against the plant."""
        return cls.from_truth(plant, WallDefects.load(path, plant))

    def with_marks(self, points_frame_mm: ArrayLike, radius_mm: float = 1.0) -> WallScene:
        """This scene with white discs at frame points (M, 2), mm."""
        points = np.asarray(points_frame_mm, dtype=np.float64).reshape(-1, 2)
        u0, e0 = self.station_origin_mm
        marks = tuple(mark(u0 + x, e0 + y, radius_mm) for x, y in points)
        return replace(self, features=self.features + marks)

    @property
    def station_origin_mm(self) -> tuple[float, float]:
        """(u, elevation) of the frame's P1 on the wall, mm."""
        station = self.plant.station
        return station.frame_origin_u_mm, station.frame_origin_elevation_mm


def pixel_of(camera: CameraSpec, pose_mm: ArrayLike, point_mm: ArrayLike) -> F64:
    """(col, row) of frame points (..., 2) seen from the platform at pose (2,), px."""
    pose = np.asarray(pose_mm, dtype=np.float64)
    point = np.asarray(point_mm, dtype=np.float64)
    s = camera.mm_per_px
    col = camera.width_px / 2 + (point[..., 0] - pose[0]) / s
    row = camera.height_px / 2 - (point[..., 1] - pose[1]) / s
    return np.stack([col, row], axis=-1)


def exposure_weights(n_poses: int) -> F64:
    """Trapezoid weights of n poses equally spaced over the exposure, summing to 1."""
    if n_poses == 1:
        return np.ones(1)
    w = np.ones(n_poses)
    w[[0, -1]] = 0.5
    weights: F64 = w / w.sum()
    return weights


def check_poses(poses_mm: ArrayLike) -> F64:
    """Poses as a finite (K, 2) float array, K >= 1; anything else raises InputError."""
    try:
        poses = np.asarray(poses_mm, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"must be numbers: {exc}", field="poses_mm") from exc
    if poses.ndim != 2 or poses.shape[1] != 2 or not 1 <= poses.shape[0] <= MAX_POSES:
        raise InputError(
            f"must have shape (K, 2), 1 <= K <= {MAX_POSES}, not {poses.shape}", field="poses_mm"
        )
    if not np.isfinite(poses).all():
        raise InputError("must be finite (NaN or infinity found)", field="poses_mm")
    return poses


class _Axes:
    """The wall coordinates of one capture's pixel rows and columns, pose by pose.

    A pose's wall is ``rows(y) @ cols(x)``: the tubes, fins and welds, and the ash
    streaks (whose lattice window is shared by all poses, so any pose's rows pair
    with any pose's columns).
    """

    def __init__(self, scene: WallScene, camera: CameraSpec, poses: F64) -> None:
        self.scene, self.camera, self.poses = scene, camera, poses
        s = camera.mm_per_px
        self.u0, self.e0 = scene.station_origin_mm
        cols = np.arange(camera.width_px, dtype=np.float64)
        rows = np.arange(camera.height_px, dtype=np.float64)
        self.col_mm: F64 = (cols - camera.width_px / 2) * s
        self.row_mm: F64 = (camera.height_px / 2 - rows) * s
        cell_u, cell_e, _ = STREAK_OCTAVE
        x, y = poses[:, 0], poses[:, 1]
        u_lo, u_hi = self.u(float(x.min()))[0], self.u(float(x.max()))[-1]
        e_lo, e_hi = self.e(float(y.min()))[-1], self.e(float(y.max()))[0]
        self.streak_u = node_range(float(u_lo), float(u_hi), cell_u)
        self.streak_e = node_range(float(e_lo), float(e_hi), cell_e)
        self.streak_values = scene.look.texture_nodes(
            len(TEXTURE_OCTAVES), self.streak_u, self.streak_e
        )
        self._rows: dict[float, F32] = {}
        self._cols: dict[float, F32] = {}

    def u(self, x_mm: float) -> F64:
        u: F64 = self.u0 + x_mm + self.col_mm
        return u

    def e(self, y_mm: float) -> F64:
        e: F64 = self.e0 + y_mm + self.row_mm
        return e

    def rows(self, y_mm: float) -> F32:
        """(H, m) row factors at a pose's y: weld, weld x streak rows, bead."""
        if y_mm not in self._rows:
            e = self.e(y_mm)
            weld, bead = self.scene.look.rows(e)
            _, cell_e, amp = STREAK_OCTAVE
            streak = interpolation_matrix(e, cell_e, *self.streak_e)
            streak *= np.float32(amp) * weld[:, None]
            self._rows[y_mm] = np.concatenate([weld[:, None], streak, bead[:, None]], axis=1)
        return self._rows[y_mm]

    def cols(self, x_mm: float) -> F32:
        """(m, W) column factors at a pose's x, in grey levels: shade, streaks, ripple."""
        if x_mm not in self._cols:
            u = self.u(x_mm)
            shade, ripple = self.scene.look.columns(u, self.camera.standoff_mm)
            shade *= np.float32(FULL_SCALE_DN)
            ripple *= np.float32(FULL_SCALE_DN)
            cell_u, _, _ = STREAK_OCTAVE
            streak = self.streak_values @ interpolation_matrix(u, cell_u, *self.streak_u).T
            streak *= shade[None, :]
            self._cols[x_mm] = np.concatenate([shade[None, :], streak, ripple[None, :]], axis=0)
        return self._cols[x_mm]

    def texture(self, x_mm: float, y_mm: float) -> tuple[F32, F32]:
        """The blotches and mottling at one pose as factors: T = left (H, n) @ right (n, W)."""
        u, e = self.u(x_mm), self.e(y_mm)
        left, right = [], []
        for octave, (cell_u, cell_e, amp) in enumerate(TEXTURE_OCTAVES):
            u_nodes = node_range(float(u[0]), float(u[-1]), cell_u)
            e_nodes = node_range(float(e[-1]), float(e[0]), cell_e)
            values = self.scene.look.texture_nodes(octave, u_nodes, e_nodes)
            left.append(amp * interpolation_matrix(e, cell_e, *e_nodes))
            right.append(values @ interpolation_matrix(u, cell_u, *u_nodes).T)
        return np.concatenate(left, axis=1), np.concatenate(right, axis=0)


def render_exposure(scene: WallScene, camera: CameraSpec, poses_mm: ArrayLike) -> F32:
    """The noiseless exposure average over the poses (K, 2), grey levels (H, W) float32.

    Exact at every pose for the tubes, fins, welds and ash streaks (the structure
    that blurs); the blotches and mottling of the deposits (cells of 8 mm and more,
    57 px at the default camera) are drawn once, at the mean pose: their own blur
    is under 1 % of full scale for blurs under 10 px.
    """
    poses = check_poses(poses_mm)
    weights = exposure_weights(len(poses))
    axes = _Axes(scene, camera, poses)
    xs, ys = poses[:, 0], poses[:, 1]
    left: list[F32] = []
    right: list[F32] = []
    # S = sum_k w_k rows(y_k) @ cols(x_k). Poses that share a y share their rows, so
    # they add up their columns first: one pose's cost at rest or moving along x.
    if len(np.unique(ys)) <= len(np.unique(xs)):
        for y in np.unique(ys):
            left.append(axes.rows(float(y)))
            right.append(_weighted(axes.cols, xs[ys == y], weights[ys == y]))
    else:
        for x in np.unique(xs):
            left.append(_weighted(axes.rows, ys[xs == x], weights[xs == x]))
            right.append(axes.cols(float(x)))
    image: F32 = np.concatenate(left, axis=1) @ np.concatenate(right, axis=0)
    mean = weights @ poses
    t_left, t_right = axes.texture(float(mean[0]), float(mean[1]))
    texture = t_left @ t_right
    texture += np.float32(1.0)
    image *= texture
    for r0, r1, c0, c1, features in _patches(scene, camera, poses):
        image[r0:r1, c0:c1] = _patch(axes, weights, features, texture, r0, r1, c0, c1)
    return image


def _weighted(factors: Callable[[float], F32], coords: F64, weights: F64) -> F32:
    """sum_k weights_k * factors(coords_k)."""
    total = np.float32(weights[0]) * factors(float(coords[0]))
    for coord, weight in zip(coords[1:], weights[1:], strict=True):
        total = total + np.float32(weight) * factors(float(coord))
    return total


def _pixel_box(
    camera: CameraSpec,
    origin_mm: tuple[float, float],
    poses: F64,
    box_mm: tuple[float, float, float, float],
) -> tuple[int, int, int, int]:
    """Rows r0:r1, columns c0:c1 a wall box touches at any pose, clipped (may be empty)."""
    s = camera.mm_per_px
    u_lo, u_hi, e_lo, e_hi = box_mm
    x = origin_mm[0] + poses[:, 0]
    y = origin_mm[1] + poses[:, 1]
    c_lo = camera.width_px / 2 + (u_lo - x.max()) / s
    c_hi = camera.width_px / 2 + (u_hi - x.min()) / s
    r_lo = camera.height_px / 2 - (e_hi - y.min()) / s
    r_hi = camera.height_px / 2 - (e_lo - y.max()) / s
    c0, c1 = max(int(np.floor(c_lo)), 0), min(int(np.ceil(c_hi)) + 1, camera.width_px)
    r0, r1 = max(int(np.floor(r_lo)), 0), min(int(np.ceil(r_hi)) + 1, camera.height_px)
    return r0, r1, c0, c1


def _patches(
    scene: WallScene, camera: CameraSpec, poses: F64
) -> list[tuple[int, int, int, int, list[Feature]]]:
    """Disjoint pixel boxes and the features drawn in each (overlapping boxes merged)."""
    boxes: list[list[Any]] = []
    for feature in scene.features:
        r0, r1, c0, c1 = _pixel_box(camera, scene.station_origin_mm, poses, feature.box_mm)
        if r0 < r1 and c0 < c1:
            boxes.append([r0, r1, c0, c1, [feature]])
    merged = True
    while merged:
        merged = False
        for i in range(len(boxes)):
            for j in range(i + 1, len(boxes)):
                a, b = boxes[i], boxes[j]
                if a[0] < b[1] and b[0] < a[1] and a[2] < b[3] and b[2] < a[3]:
                    boxes[i] = [
                        min(a[0], b[0]),
                        max(a[1], b[1]),
                        min(a[2], b[2]),
                        max(a[3], b[3]),
                        a[4] + b[4],
                    ]
                    del boxes[j]
                    merged = True
                    break
            if merged:
                break
    return [(b[0], b[1], b[2], b[3], b[4]) for b in boxes]


def _patch(
    axes: _Axes,
    weights: F64,
    features: list[Feature],
    texture: F32,
    r0: int,
    r1: int,
    c0: int,
    c1: int,
) -> F32:
    """The exposure average of one patch.

    The features' layers are drawn once, at the first pose, on a grid wide enough for
    every pose, and sampled for the others with a bilinear sub-pixel shift; the wall
    under them is exact at every pose.
    """
    camera, poses = axes.camera, axes.poses
    s = camera.mm_per_px
    # Pose k sees, at pixel (r, c), what pose 0 sees at (r - dr_k, c + dc_k).
    dc = (poses[:, 0] - poses[0, 0]) / s
    dr = (poses[:, 1] - poses[0, 1]) / s
    g0, g1 = r0 + int(np.floor(-dr.max())), r1 + int(np.ceil(-dr.min())) + 1
    h0, h1 = c0 + int(np.floor(dc.min())), c1 + int(np.ceil(dc.max())) + 1
    u = axes.u(float(poses[0, 0]))
    e = axes.e(float(poses[0, 1]))
    s_u = u[0] + np.arange(h0, h1) * s
    s_e = e[0] - np.arange(g0, g1) * s
    mult = np.ones((g1 - g0, h1 - h0), dtype=np.float32)
    add = np.zeros((g1 - g0, h1 - h0), dtype=np.float32)
    for feature in features:
        m, a = feature.layer(s_u[None, :], s_e[:, None])
        mult *= m
        add = add * m + np.float32(FULL_SCALE_DN) * a
    out = np.zeros((r1 - r0, c1 - c0), dtype=np.float32)
    tex = texture[r0:r1, c0:c1]
    adds = bool(add.any())  # most kinds only darken: skip their zero layer
    for k, ((x, y), w) in enumerate(zip(poses, weights, strict=True)):
        value = axes.rows(float(y))[r0:r1] @ axes.cols(float(x))[:, c0:c1]
        value *= tex
        at = (r0 - float(dr[k]) - g0, c0 + float(dc[k]) - h0, r1 - r0, c1 - c0)
        value *= _shifted(mult, *at)
        if adds:
            value += _shifted(add, *at)
        value *= np.float32(w)
        out += value
    return out


def _shifted(grid: F32, row: float, col: float, height: int, width: int) -> F32:
    """grid sampled bilinearly at rows row..row+height-1, columns col..col+width-1."""
    i, j = int(np.floor(row)), int(np.floor(col))
    fr, fc = np.float32(row - i), np.float32(col - j)
    top = (
        grid[i : i + height, j : j + width] * (1 - fc)
        + grid[i : i + height, j + 1 : j + width + 1] * fc
    )
    bottom = (
        grid[i + 1 : i + height + 1, j : j + width] * (1 - fc)
        + grid[i + 1 : i + height + 1, j + 1 : j + width + 1] * fc
    )
    out = top * (1 - fr) + bottom * fr
    return out.astype(np.float32, copy=False)
