"""Fastest order on random defect sets of the default robot: time saved, gap, time taken.

Run: ``.venv/bin/python bench/bench_routing.py`` (about a minute). Prints the table
in ``docs/routing.md``.

Ten seeded sets each of 8, 20 and 50 defects, plus a start, drawn from the cells
where the default robot (``missions/robot.json``) can hold still
(``workspace_map`` at 10 mm), no dwells (they do not depend on the order), with
the ``trapezoid`` profile (v_max 200 mm/s, a_max 200 mm/s^2) and ``time_optimal``
(the robot's own limits). Per row, over the ten sets: the plan time of the
given (random) order and of the fastest order found; the time saved against the
given order and against nearest-neighbour (both planned with the same matrix);
the gap to the exact optimum (8 defects: exact by Held-Karp, and the local
search run on the same sets for comparison) or to the 1-tree lower bound (20,
50); wall time of ``fastest_order`` (the matrix, the search and the bound) and
of the matrix alone, and the process CPU time of ``fastest_order`` (the machine is
shared: wall time waits for other work, CPU time does not); how many reordered
missions ``plan_mission`` accepts, in the time reported.
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from cdpr_core import Mission, RobotConfig, plan_mission, workspace_map
from cdpr_core.errors import PlanningError
from cdpr_core.routing import fastest_order, reordered_mission, segment_times

ROOT = Path(__file__).resolve().parent.parent
ROBOT = RobotConfig.load(ROOT / "missions" / "robot.json")
SIZES = (8, 20, 50)
SETS = 10
PROFILES = {
    "trapezoid": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 200},
    "time_optimal": {"kind": "time_optimal"},
}


def defect_sets(n: int) -> list[np.ndarray]:
    """SETS seeded sets of n defects and a start, inside the static workspace, (n + 1, 2)."""
    area = workspace_map(ROBOT, 10.0)
    rows, cols = np.nonzero(area.feasible)
    out = []
    for seed in range(SETS):
        pick = np.random.default_rng(1000 * n + seed).choice(rows.size, n + 1, replace=False)
        out.append(np.stack([area.x_mm[cols[pick]], area.y_mm[rows[pick]]], axis=1))
    return out


def mission_of(points: np.ndarray, profile: dict[str, object]) -> Mission:
    return Mission(
        name="bench_routing",
        waypoints=[{"x_mm": float(x), "y_mm": float(y)} for x, y in points],
        profile=profile,
    )


def pct(part: float, whole: float) -> float:
    return 100.0 * part / whole if whole else 0.0


def row(n: int, kind: str) -> str:
    given, best, vs_given, vs_nn, gaps, ls_gaps = [], [], [], [], [], []
    took, cpu, matrix, planned = [], [], [], 0
    for points in defect_sets(n):
        mission = mission_of(points, PROFILES[kind])
        start, start_cpu = time.perf_counter(), time.process_time()
        result = fastest_order(mission, ROBOT)
        took.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
        start = time.perf_counter()
        times = segment_times(mission, ROBOT)
        matrix.append(time.perf_counter() - start)
        given.append(result.given_time_s)
        best.append(result.time_s)
        vs_given.append(pct(result.time_saved_s, result.given_time_s))
        vs_nn.append(
            pct(result.nearest_neighbour_time_s - result.time_s, result.nearest_neighbour_time_s)
        )
        gaps.append(100.0 * result.gap_fraction)
        if result.method == "exact":  # how far the local search alone lands from the optimum
            alone = fastest_order(mission, ROBOT, times=times, exact_limit=0)
            ls_gaps.append(pct(alone.time_s - result.time_s, result.time_s))
        try:
            plan = plan_mission(reordered_mission(mission, result.order), ROBOT)
            planned += abs(plan.duration_s - result.time_s) < 1e-9
        except PlanningError:
            pass
    method = "exact" if n <= 10 else "local search"
    gap = (
        f"0 (exact); local search alone: {statistics.mean(ls_gaps):.2f} / {max(ls_gaps):.2f}"
        if ls_gaps
        else f"{statistics.mean(gaps):.2f} / {max(gaps):.2f} (to the bound)"
    )
    return (
        f"| {n} | {kind} | {method} | {statistics.mean(given):.1f} | {statistics.mean(best):.1f} "
        f"| {statistics.mean(vs_given):.1f} ({min(vs_given):.1f}..{max(vs_given):.1f}) "
        f"| {statistics.mean(vs_nn):.1f} ({min(vs_nn):.1f}..{max(vs_nn):.1f}) | {gap} "
        f"| {statistics.median(took):.2f} / {max(took):.2f} | {statistics.median(cpu):.2f} "
        f"| {statistics.median(matrix):.2f} "
        f"| {planned}/{SETS} |"
    )


def main() -> None:
    began = time.perf_counter()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"{SETS} sets per row; {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores, load average {load:.1f} at the start"
    )
    print()
    print(
        "| defects | profile | method | given order s | fastest s | saved vs given % "
        "(min..max) | saved vs nearest-neighbour % (min..max) | gap % mean / max "
        "| order time s median / max | CPU s median | matrix s median | plans feasible, same time |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for n in SIZES:
        for kind in PROFILES:
            print(row(n, kind), flush=True)
    print()
    print(f"bench ran {time.perf_counter() - began:.0f} s")


if __name__ == "__main__":
    main()
