"""A capture: the exposure render with sensor noise, and what it shows and how sharp it is.

``render_capture(scene, camera, poses_mm, seed)`` renders the wall over the poses
of the exposure (the simulator's true path, samples equally spaced in time from the
exposure's start to its end, the first one the image's geometry), adds the sensor's
read noise (Gaussian, ``read_noise`` grey levels) and rounds to 8 bits. Its
``Capture`` records:

- ``blur_px``: the path length of the poses over the exposure / mm per pixel,
  ``sharp = blur_px <= max_blur_px``: the verdict comes from the trajectory;
- ``sharpness``: the variance of the 4-neighbour Laplacian of the pixels
  (``L = I[r-1,c] + I[r+1,c] + I[r,c-1] + I[r,c+1] - 4 I[r,c]`` over the interior,
  grey levels squared). It measures edge content, so it depends on the scene:
  compare it with a capture of the same place at rest, not with a fixed number;
- the footprint: the rectangle in frame mm, and the wall's tubes and elevations in it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import lru_cache
from statistics import NormalDist
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from app.camera.blas import one_blas_thread
from app.camera.render import WallScene, check_poses, render_exposure
from cdpr_core import CameraSpec, describe_point, frame_to_wall

U8 = NDArray[np.uint8]


@dataclass(frozen=True)
class Capture:
    """The metadata of one capture (JSON-safe through ``to_dict``)."""

    wall: str
    pose_mm: tuple[float, float]
    end_pose_mm: tuple[float, float]
    n_poses: int
    estimate_mm: tuple[float, float] | None
    position_error_mm: float | None
    place: str
    width_px: int
    height_px: int
    mm_per_px: float
    exposure_ms: float
    footprint_frame_mm: tuple[float, float, float, float]
    tubes: tuple[int, ...]
    elevation_mm: tuple[float, float]
    blur_px: float
    max_blur_px: float
    sharp: bool
    sharpness: float
    seed: int
    defects_in_view: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def laplacian_variance(image: NDArray[Any]) -> float:
    """Variance of the 4-neighbour Laplacian over the image's interior, grey levels^2."""
    img = image.astype(np.int16)  # exact for 8-bit pixels: |L| <= 1020
    lap = img[:-2, 1:-1] + img[2:, 1:-1]
    lap += img[1:-1, :-2]
    lap += img[1:-1, 2:]
    lap -= 4 * img[1:-1, 1:-1]
    flat = lap.astype(np.float32).ravel()
    mean = float(flat.sum(dtype=np.float64)) / flat.size
    return float(np.dot(flat, flat)) / flat.size - mean * mean


@lru_cache(maxsize=8)
def _normal_table(sigma: float) -> NDArray[np.float32]:
    """65536 quantiles of N(0, sigma^2): indexing it with uniform 16-bit integers draws
    Gaussian noise (cut at 4.3 sigma) twice as fast as standard_normal."""
    dist = NormalDist(0.0, sigma)
    return np.array([dist.inv_cdf((i + 0.5) / 65536) for i in range(65536)], dtype=np.float32)


def sensor_noise(shape: tuple[int, int], sigma: float, seed: int) -> NDArray[np.float32]:
    """Seeded Gaussian read noise, standard deviation sigma grey levels."""
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, 65536, size=shape, dtype=np.uint16)
    return np.take(_normal_table(float(sigma)), draws)


def path_length_mm(poses: NDArray[np.float64]) -> float:
    return float(np.hypot(*np.diff(poses, axis=0).T).sum()) if len(poses) > 1 else 0.0


def footprint_frame_mm(
    camera: CameraSpec, pose_mm: tuple[float, float]
) -> tuple[float, float, float, float]:
    """(x_min, y_min, x_max, y_max) of the image on the crown plane, frame mm."""
    x, y = pose_mm
    half_w, half_h = camera.footprint_width_mm / 2, camera.footprint_height_mm / 2
    return (x - half_w, y - half_h, x + half_w, y + half_h)


def tubes_in(scene: WallScene, box: tuple[float, float, float, float]) -> tuple[int, ...]:
    """Numbers of the tubes whose crowns or flanks the frame box shows, ascending."""
    wall = scene.plant.station_wall
    corners = frame_to_wall(scene.plant, np.array([box[0], box[2]]), np.array([box[1], box[3]]))
    u_lo, u_hi = float(corners.u_mm[0]), float(corners.u_mm[1])
    numbers = np.arange(wall.first_tube_number, wall.last_tube_number + 1)
    axes = wall.tube_axis_u_mm(numbers)
    r = wall.tube_od_mm / 2
    seen = (axes + r >= u_lo) & (axes - r <= u_hi)
    return tuple(int(n) for n in numbers[seen])


def render_capture(
    scene: WallScene,
    camera: CameraSpec,
    poses_mm: ArrayLike,
    seed: int,
    *,
    estimate_mm: ArrayLike | None = None,
) -> tuple[U8, Capture]:
    """The 8-bit grey image (height_px, width_px) of an exposure and its metadata.

    ``poses_mm`` (K, 2): the platform's true frame positions over the exposure, equally
    spaced in time, first at its start, last at its end (K = 1: at rest). Spacing
    above a pixel shows as separate copies: give at least blur_px + 1 poses (the
    control loop's 1 kHz samples are 1.4 px apart at 200 mm/s and the default camera).
    ``estimate_mm`` (2,): the sensors' estimate of the first pose, recorded beside it.
    The same arguments give the same pixels. BLAS runs on one thread meanwhile
    (``app.camera.blas``): call it from a worker, never from the realtime loop.
    """
    with one_blas_thread():
        return _render_capture(scene, camera, poses_mm, seed, estimate_mm)


def _render_capture(
    scene: WallScene,
    camera: CameraSpec,
    poses_mm: ArrayLike,
    seed: int,
    estimate_mm: ArrayLike | None,
) -> tuple[U8, Capture]:
    poses = check_poses(poses_mm)
    image = render_exposure(scene, camera, poses)
    if camera.read_noise > 0:
        image += sensor_noise((camera.height_px, camera.width_px), camera.read_noise, seed)
    np.clip(image, 0.0, 255.0, out=image)
    image += np.float32(0.5)  # round, not truncate
    pixels = image.astype(np.uint8)

    pose = (float(poses[0, 0]), float(poses[0, 1]))
    blur_px = path_length_mm(poses) / camera.mm_per_px
    box = footprint_frame_mm(camera, pose)
    corners = frame_to_wall(scene.plant, np.array([box[0], box[2]]), np.array([box[1], box[3]]))
    estimate: tuple[float, float] | None = None
    error: float | None = None
    if estimate_mm is not None:
        est = np.asarray(estimate_mm, dtype=np.float64).reshape(2)
        estimate = (float(est[0]), float(est[1]))
        error = float(np.hypot(est[0] - pose[0], est[1] - pose[1]))
    u_lo, u_hi = float(corners.u_mm[0]), float(corners.u_mm[1])
    e_lo, e_hi = float(corners.elevation_mm[0]), float(corners.elevation_mm[1])
    in_view = tuple(
        defect_id
        for defect_id, feature in zip(scene.defect_ids, scene.features, strict=False)
        if u_lo <= feature.u_mm <= u_hi and e_lo <= feature.e_mm <= e_hi
    )
    capture = Capture(
        wall=scene.plant.station_wall.name,
        pose_mm=pose,
        end_pose_mm=(float(poses[-1, 0]), float(poses[-1, 1])),
        n_poses=len(poses),
        estimate_mm=estimate,
        position_error_mm=error,
        place=describe_point(scene.plant, *pose),
        width_px=camera.width_px,
        height_px=camera.height_px,
        mm_per_px=camera.mm_per_px,
        exposure_ms=camera.exposure_ms,
        footprint_frame_mm=box,
        tubes=tubes_in(scene, box),
        elevation_mm=(e_lo, e_hi),
        blur_px=blur_px,
        max_blur_px=camera.max_blur_px,
        sharp=blur_px <= camera.max_blur_px,
        sharpness=laplacian_variance(pixels),
        seed=seed,
        defects_in_view=in_view,
    )
    return pixels, capture
