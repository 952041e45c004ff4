"""Planner speed: the paper's mission and a 1,000-waypoint mission, vs a plain Python loop.

Run: ``make bench`` (or ``.venv/bin/python bench/bench_planner.py``). Prints
medians over repeats. Targets on the 2-core reference machine: the paper's
mission under 10 ms, the 1,000-waypoint mission under 300 ms, and at least 50x
faster than the per-sample loop doing the same computation and checks.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from cdpr_core import (
    Mission,
    RobotConfig,
    cable_accels_mm_s2,
    cable_lengths_mm,
    cable_speeds_mm_s,
    driven_tensions_n,
    plan_mission,
)
from cdpr_core.allocator import tune_allocator
from cdpr_core.robot import GRAVITY_MM_S2

ROOT = Path(__file__).resolve().parent.parent


def median_ms(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1000)
    return statistics.median(times)


def random_walk_mission(n: int, seed: int = 7) -> Mission:
    """Defects close together, as on a boiler wall: steps of 20-80 mm inside the workspace."""
    rng = np.random.default_rng(seed)
    points = [np.array([1000.0, 800.0])]
    while len(points) < n:
        angle = rng.uniform(0, 2 * np.pi)
        step = rng.uniform(20, 80) * np.array([np.cos(angle), np.sin(angle)])
        nxt = points[-1] + step
        if 300 <= nxt[0] <= 1700 and 400 <= nxt[1] <= 1200:
            points.append(nxt)
    return Mission.model_validate(
        {
            "name": "random_walk_1000",
            "waypoints": [{"x_mm": float(x), "y_mm": float(y)} for x, y in points],
            "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 400},
            "control_rate_hz": 1000,
        }
    )


def plain_loop_plan(mission: Mission, robot: RobotConfig) -> int:
    """The same sampling, kinematics, tensions and checks, one sample at a time.

    Like the plan, it keeps what it computes: one row per sample.
    """
    rate = mission.control_rate_hz
    prof = mission.profile
    anchors = robot.anchors_mm.tolist()
    pts = [(w.x_mm, w.y_mm) for w in mission.waypoints]
    bad = 0
    rows = []
    for (x0, y0), (x1, y1) in zip(pts[:-1], pts[1:], strict=True):
        d = math.hypot(x1 - x0, y1 - y0)
        nx, ny = (x1 - x0) / d, (y1 - y0) / d
        if prof.kind == "equal_thirds":
            v, a = prof.v_max_mm_s, 2 * prof.v_max_mm_s**2 / d
        else:
            v, a = min(prof.v_max_mm_s, math.sqrt(prof.a_max_mm_s2 * d)), prof.a_max_mm_s2
        t_total = d / v + v / a
        cycles = max(1, math.ceil(t_total * rate - 1e-9))
        k = t_total / (cycles / rate)
        v, a, t_total = v * k, a * k * k, cycles / rate
        ta = v / a
        for i in range(1, cycles + 1):
            t = i / rate
            if t <= ta:
                s, sd, sdd = 0.5 * a * t * t, a * t, a
            elif t > t_total - ta:
                r = t_total - t
                s, sd, sdd = d - 0.5 * a * r * r, a * r, -a
            else:
                s, sd, sdd = v * t - v * v / (2 * a), v, 0.0
            px, py = x0 + s * nx, y0 + s * ny
            vx, vy, ax, ay = sd * nx, sd * ny, sdd * nx, sdd * ny
            ux, uy, lengths, speeds, accels = [], [], [], [], []
            for j, (cx, cy) in enumerate(anchors):
                dx, dy = px - cx, py - cy
                length = math.hypot(dx, dy)
                speed = (dx * vx + dy * vy) / length
                accel = (vx * vx + vy * vy + dx * ax + dy * ay) / length - speed * speed / length
                lengths.append(length)
                speeds.append(speed)
                accels.append(accel)
                ux.append(-dx / length)
                uy.append(-dy / length)
                limit = robot.sensor_speed_max_mm_s if j in (0, 3) else robot.cable_speed_max_mm_s
                bad += abs(speed) > limit
                bad += j in (1, 2) and abs(accel) > robot.cable_accel_max_mm_s2
            m, fp = robot.platform_mass_kg, robot.passive_force_n
            bx = m * ax / 1000 - fp * (ux[0] + ux[3])
            by = m * (ay + GRAVITY_MM_S2) / 1000 - fp * (uy[0] + uy[3])
            det = ux[1] * uy[2] - uy[1] * ux[2]
            t2 = (bx * uy[2] - by * ux[2]) / det
            t3 = (ux[1] * by - uy[1] * bx) / det
            for tension in (t2, t3):
                bad += not robot.tension_min_n <= tension <= robot.tension_max_n
            edge = min(px, robot.frame_width_mm - px, py, robot.frame_height_mm - py)
            bad += edge < robot.edge_margin_mm
            rows.append((t, px, py, vx, vy, ax, ay, *lengths, *speeds, *accels, t2, t3))
    return len(rows)


def per_sample_engine_loop(mission: Mission, robot: RobotConfig) -> int:
    """The naive way: the same profile, then the engine's functions called one sample at a time."""
    plan = plan_mission(mission, robot)  # only for the per-sample p, v, a it would compute
    bad = 0
    for p, v, a in zip(plan.position_mm, plan.velocity_mm_s, plan.accel_mm_s2, strict=True):
        lengths = cable_lengths_mm(robot, p[None])
        speeds = cable_speeds_mm_s(robot, p[None], v[None])
        accels = cable_accels_mm_s2(robot, p[None], v[None], a[None])
        tensions = driven_tensions_n(robot, p[None], a[None])
        bad += int((np.abs(speeds[0, 1:3]) > robot.cable_speed_max_mm_s).any())
        bad += int((np.abs(accels[0, 1:3]) > robot.cable_accel_max_mm_s2).any())
        bad += int((tensions < robot.tension_min_n).any() or (tensions > robot.tension_max_n).any())
        bad += int(lengths.min() <= 0)
    return bad


def main() -> None:
    robot = RobotConfig.load(ROOT / "missions" / "robot.json")
    paper = Mission.load(ROOT / "missions" / "paper_example.json")
    walk = random_walk_mission(1000)
    paper_plan = plan_mission(paper, robot)
    walk_plan = plan_mission(walk, robot)
    default_ms = median_ms(lambda: plan_mission(paper, robot), repeats=31)
    tuned = tune_allocator()  # what the console process does at start (cdpr_core/allocator.py)
    paper_ms = median_ms(lambda: plan_mission(paper, robot), repeats=31)
    walk_ms = median_ms(lambda: plan_mission(walk, robot), repeats=7)
    loop_ms = median_ms(lambda: plain_loop_plan(paper, robot), repeats=3)
    start = time.perf_counter()
    per_sample_engine_loop(paper, robot)
    naive_ms = (time.perf_counter() - start) * 1000
    print(f"{'mission':<34}{'samples':>10}{'median ms':>12}")
    print(f"{'paper, 1 kHz, default allocator':<34}{paper_plan.t_s.size:>10}{default_ms:>12.2f}")
    label = "paper, 1 kHz, tuned allocator" if tuned else "paper, 1 kHz (allocator not tunable)"
    print(f"{label:<34}{paper_plan.t_s.size:>10}{paper_ms:>12.2f}")
    print(f"{'1,000-waypoint walk, 1 kHz':<34}{walk_plan.t_s.size:>10}{walk_ms:>12.2f}")
    print(f"{'paper example, plain Python loop':<34}{paper_plan.t_s.size:>10}{loop_ms:>12.2f}")
    print(f"{'paper, engine called per sample':<34}{paper_plan.t_s.size:>10}{naive_ms:>12.2f}")
    print(f"speed-up over the hand-written scalar loop: {loop_ms / paper_ms:.0f}x")
    print(f"speed-up over the engine called per sample: {naive_ms / paper_ms:.0f}x")
    print(
        f"targets: paper < 10 ms: {'met' if paper_ms < 10 else 'MISSED'}; "
        f"1,000 waypoints < 300 ms: {'met' if walk_ms < 300 else 'MISSED'}; "
        f">= 50x the scalar loop: {'met' if loop_ms / paper_ms >= 50 else 'MISSED'}; "
        f">= 50x the per-sample engine: {'met' if naive_ms / paper_ms >= 50 else 'MISSED'}"
    )


if __name__ == "__main__":
    main()
