"""Capture render time: a 1280 x 960 picture of the demo wall, at rest and moving.

Run: ``.venv/bin/python bench/bench_camera.py`` (about a minute). Prints the table
in ``docs/camera.md``. ``--samples`` writes its pictures instead:
``docs/screenshots/camera_sample.png`` (waypoint 2 of the paper mission at rest) and
``docs/screenshots/camera_blur.png`` (a crop of waypoint 3 at rest, and moving at
200 mm/s during the exposure).

Cases, each rendered REPEAT times after one warm-up, with the default camera
(``missions/robot.json``) over the demo wall (``missions/wall_defects.json``) at
the paper mission's waypoint 3 (tube 79 on the butt weld; two defects in view):

- at rest: one pose;
- moving along x: 10 poses over the 5 ms exposure at 200 mm/s (7.1 px of blur);
- moving diagonally: 10 poses, 200 mm/s at 53 deg (no pose shares an x or a y
  with another: the slowest case of the render).

``render_capture`` is timed whole (render, noise, 8-bit rounding, Laplacian, the
footprint); ``encode_png`` and ``store_png`` (fsync included) separately. The
render always runs its BLAS on one thread (``app.camera.blas``, thread-local);
each case runs in a child process twice, with ``OPENBLAS_NUM_THREADS`` unset and
set to 1, to show that the process-wide setting no longer matters. Wall time waits
for other work on a shared machine, so the process CPU time is given beside it,
and the load average before and after.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
REPEAT = 30
CASES = {
    "at rest": (0.0, 0.0, 1),
    "moving along x, 10 poses": (200.0, 0.0, 10),
    "moving diagonally, 10 poses": (120.0, 160.0, 10),
}


def child(case: str) -> dict[str, float]:
    import numpy as np

    from app.camera import WallScene, encode_png, render_capture, store_png
    from cdpr_core import Plant, RobotConfig

    plant = Plant.load(ROOT / "missions" / "plant.json")
    camera = RobotConfig.load(ROOT / "missions" / "robot.json").camera
    scene = WallScene.load(plant, ROOT / "missions" / "wall_defects.json")
    vx, vy, k = CASES[case]
    t = np.linspace(0.0, camera.exposure_s, k)[:, None]
    poses = np.array([1000.0, 700.0]) + t * np.array([vx, vy])
    render_capture(scene, camera, poses, seed=0)  # warm-up
    wall, cpu, png, store = [], [], [], []
    with tempfile.TemporaryDirectory() as data_dir:
        for i in range(REPEAT):
            w0, c0 = time.perf_counter(), time.process_time()
            image, capture = render_capture(scene, camera, poses, seed=i)
            wall.append(time.perf_counter() - w0)
            cpu.append(time.process_time() - c0)
            p0 = time.perf_counter()
            data = encode_png(image)
            png.append(time.perf_counter() - p0)
            s0 = time.perf_counter()
            store_png(data_dir, data)
            store.append(time.perf_counter() - s0)
    return {
        "median_ms": 1000 * statistics.median(wall),
        "p90_ms": 1000 * sorted(wall)[int(0.9 * len(wall))],
        "cpu_median_ms": 1000 * statistics.median(cpu),
        "png_median_ms": 1000 * statistics.median(png),
        "store_median_ms": 1000 * statistics.median(store),
        "png_kb": len(data) / 1024,
        "blur_px": capture.blur_px,
    }


def run(case: str, one_thread: bool) -> dict[str, float]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    if one_thread:
        env["OPENBLAS_NUM_THREADS"] = "1"
    else:
        env.pop("OPENBLAS_NUM_THREADS", None)
    out = subprocess.run(
        [sys.executable, __file__, "--child", case],
        env=env,
        check=True,
        capture_output=True,
        text=True,
    )
    result: dict[str, float] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def main() -> None:
    load_before = os.getloadavg()
    print(
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}; load average before "
        + " ".join(f"{x:.2f}" for x in load_before)
    )
    print(f"{REPEAT} captures per case, 1280 x 960, default camera, demo wall at waypoint 3\n")
    print(
        "| case | OPENBLAS_NUM_THREADS | median ms | p90 ms | CPU median ms | blur px "
        "| PNG encode ms | store ms | PNG KiB |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for case in CASES:
        for one_thread in (False, True):
            r = run(case, one_thread)
            threads = "1" if one_thread else "unset"
            print(
                f"| {case} | {threads} | {r['median_ms']:.1f} | {r['p90_ms']:.1f} "
                f"| {r['cpu_median_ms']:.1f} | {r['blur_px']:.1f} | {r['png_median_ms']:.1f} "
                f"| {r['store_median_ms']:.1f} | {r['png_kb']:.0f} |"
            )
    print("\nload average after " + " ".join(f"{x:.2f}" for x in os.getloadavg()))


def samples() -> None:
    import numpy as np

    from app.camera import WallScene, encode_png, render_capture
    from cdpr_core import Plant, RobotConfig

    plant = Plant.load(ROOT / "missions" / "plant.json")
    camera = RobotConfig.load(ROOT / "missions" / "robot.json").camera
    scene = WallScene.load(plant, ROOT / "missions" / "wall_defects.json")
    out = ROOT / "docs" / "screenshots"
    image, capture = render_capture(scene, camera, [(400.0, 1150.0)], seed=12)
    (out / "camera_sample.png").write_bytes(encode_png(image))
    print("camera_sample.png:", json.dumps(capture.to_dict()))
    t = np.linspace(0.0, camera.exposure_s, 10)[:, None]
    moving = np.array([1000.0, 700.0]) + t * np.array([120.0, 160.0])
    rest, still = render_capture(scene, camera, [(1000.0, 700.0)], seed=12)
    blurred, blur = render_capture(scene, camera, moving, seed=12)
    crop = (slice(330, 630), slice(440, 840))  # the weld defect, 300 x 400 px
    gap = np.full((300, 8), 255, dtype=np.uint8)
    (out / "camera_blur.png").write_bytes(encode_png(np.hstack([rest[crop], gap, blurred[crop]])))
    for name, c in (("at rest", still), ("moving", blur)):
        print(
            f"camera_blur.png {name}: blur {c.blur_px:.2f} px, sharp {c.sharp}, "
            f"Laplacian variance {c.sharpness:.1f}"
        )


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--child":
        print(json.dumps(child(sys.argv[2])))
    elif sys.argv[1:] == ["--samples"]:
        samples()
    else:
        main()
