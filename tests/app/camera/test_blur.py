"""Motion blur from the trajectory: its length, the verdict, and what the pixels say."""

from __future__ import annotations

import numpy as np
import pytest

from app.camera import WallScene, laplacian_variance, render_capture
from cdpr_core import CameraSpec


def _moving(
    start: tuple[float, float], velocity_mm_s: tuple[float, float], camera: CameraSpec, k: int
) -> np.ndarray:
    """k poses equally spaced in time over the exposure, at constant velocity."""
    t = np.linspace(0.0, camera.exposure_s, k)[:, None]
    return np.asarray(start) + t * np.asarray(velocity_mm_s)


@pytest.mark.parametrize(
    ("velocity", "exposure_ms", "k"),
    [
        ((200.0, 0.0), 5.0, 10),
        ((0.0, 150.0), 5.0, 12),
        ((120.0, -160.0), 5.0, 20),  # 200 mm/s diagonally
        ((100.0, 0.0), 2.0, 4),
        ((300.0, 300.0), 8.0, 40),
    ],
)
def test_blur_length_is_speed_times_exposure_over_the_scale(
    demo_scene: WallScene, velocity: tuple[float, float], exposure_ms: float, k: int
) -> None:
    camera = CameraSpec(exposure_ms=exposure_ms)
    poses = _moving((1000.0, 700.0), velocity, camera, k)
    _, capture = render_capture(demo_scene, camera, poses, seed=5)
    speed = float(np.hypot(*velocity))
    expected = speed * camera.exposure_s / camera.mm_per_px
    assert capture.blur_px == pytest.approx(expected, rel=0.10)
    assert capture.blur_px > camera.max_blur_px and not capture.sharp


def test_a_capture_at_rest_is_sharp_and_sharper_in_its_pixels(demo_scene: WallScene) -> None:
    camera = CameraSpec()
    still, at_rest = render_capture(demo_scene, camera, [(1000.0, 700.0)] * 6, seed=5)
    blurred, moving = render_capture(
        demo_scene, camera, _moving((1000.0, 700.0), (120.0, 160.0), camera, 12), seed=5
    )
    assert at_rest.blur_px == 0.0 and at_rest.sharp
    assert moving.blur_px == pytest.approx(200 * 0.005 / camera.mm_per_px, rel=0.1)
    assert not moving.sharp
    assert at_rest.sharpness > 1.5 * moving.sharpness
    assert at_rest.sharpness == pytest.approx(laplacian_variance(still))


def test_a_slow_creep_under_the_threshold_is_still_sharp(demo_scene: WallScene) -> None:
    camera = CameraSpec()  # 1 px is 0.14 mm; 20 mm/s over 5 ms is 0.1 mm
    _, capture = render_capture(
        demo_scene, camera, _moving((1000.0, 700.0), (20.0, 0.0), camera, 5), seed=1
    )
    assert capture.blur_px == pytest.approx(0.711, abs=0.01) and capture.sharp


def test_the_render_integrates_the_path(bare_scene: WallScene) -> None:
    """A mark smears along the motion by the blur length: the blur is in the pixels."""
    camera = CameraSpec(read_noise=0.0)
    point = (1000.0, 1000.0)
    scene = bare_scene.with_marks([point], radius_mm=0.5)
    plain, _ = render_capture(bare_scene, camera, [(1000.0, 1000.0)], seed=0)
    still, _ = render_capture(scene, camera, [(1000.0, 1000.0)], seed=0)
    poses = _moving((1000.0, 1000.0), (400.0, 0.0), camera, 30)  # 2 mm: 14 px
    smeared, capture = render_capture(scene, camera, poses, seed=0)
    plain_moving, _ = render_capture(bare_scene, camera, poses, seed=0)

    def width(image: np.ndarray, base: np.ndarray) -> int:
        row = 480
        lit = np.nonzero(image[row].astype(int) - base[row].astype(int) > 1)[0]
        return int(lit.max() - lit.min() + 1)

    grown = width(smeared, plain_moving) - width(still, plain)
    assert grown == pytest.approx(capture.blur_px, abs=2.0)
    # The wall moves left in the picture as the platform moves right.
    assert (
        np.nonzero(smeared[480].astype(int) - plain_moving[480].astype(int) > 10)[0].min() < 640 - 5
    )


def test_poses_are_checked(demo_scene: WallScene) -> None:
    from cdpr_core import InputError

    camera = CameraSpec()
    for bad in ([], [[1.0, 2.0, 3.0]], [[np.nan, 1.0]], "here", np.zeros((10_001, 2))):
        with pytest.raises(InputError, match="poses_mm"):
            render_capture(demo_scene, camera, bad, seed=0)


@pytest.mark.parametrize("velocity", [(200.0, 0.0), (120.0, 160.0), (0.0, 300.0)])
def test_the_fast_exposure_is_the_average_of_its_poses(
    demo_scene: WallScene, velocity: tuple[float, float]
) -> None:
    """Against the definition: each pose rendered alone, averaged with the same weights.

    The differences are the deposits' blotches drawn at the mean pose and the defects'
    bilinear sub-pixel shifts: a few grey levels at most, a few hundredths on average.
    """
    from app.camera import exposure_weights, render_exposure

    camera = CameraSpec(read_noise=0.0)
    poses = _moving((1000.0, 700.0), velocity, camera, 10)
    weights = exposure_weights(len(poses))
    brute = sum(
        w * render_exposure(demo_scene, camera, p[None])
        for w, p in zip(weights, poses, strict=True)
    )
    diff = np.abs(render_exposure(demo_scene, camera, poses) - brute)
    assert diff.mean() < 0.1 and diff.max() < 10.0
