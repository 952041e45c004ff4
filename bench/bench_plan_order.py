"""POST /plans with order 'fastest' as the console runs it: the plan service, one plan worker
process, the ordering and then the plan of the reordered mission, handed back as a file.

Run: ``PYTHONPATH=. .venv/bin/python bench/bench_plan_order.py`` (about half a minute).
The same seeded sets as ``bench_routing.py`` (the first five of each size), time_optimal.
Per size: the wall time of ``PlanService.plan_ordered(mission, "fastest")`` (median /
max), how much of it is ordering (``ordering_s``: the matrix and the search, timed in
the worker), the plan of the reordered mission alone (planned again in process), and
when the first progress report arrived. The worker is started and warmed up first, as
a console's is after its first plan.
"""

from __future__ import annotations

import os
import statistics
import time

from app.plans import PlanService, PlanWorkers
from bench.bench_routing import PROFILES, ROBOT, defect_sets, mission_of
from cdpr_core import plan_mission

SIZES = (20, 50)
SETS = 5


def main() -> None:
    service = PlanService(ROBOT, workers=PlanWorkers(ROBOT, workers=1))
    began = time.perf_counter()
    try:
        service.plan_ordered(mission_of(defect_sets(8)[0], PROFILES["time_optimal"]), "fastest")
        print(f"{SETS} sets per row; load average {os.getloadavg()[0]:.1f} at the start\n")
        print(
            "| defects | request s median / max | ordering s median | plan alone s median "
            "| first progress after s median | saved % mean |"
        )
        print("|---|---|---|---|---|---|")
        for n in SIZES:
            took, ordering, planning, first, saved = [], [], [], [], []
            for points in defect_sets(n)[:SETS]:
                mission = mission_of(points, PROFILES["time_optimal"])
                heard: list[float] = []
                start = time.perf_counter()
                plan, route = service.plan_ordered(
                    mission,
                    "fastest",
                    on_progress=lambda _f, heard=heard: heard.append(time.perf_counter()),
                )
                took.append(time.perf_counter() - start)
                first.append((heard[0] if heard else time.perf_counter()) - start)
                ordering.append(route["ordering_s"])
                again = time.perf_counter()
                plan_mission(plan.mission, ROBOT)
                planning.append(time.perf_counter() - again)
                saved.append(100 * route["time_saved_s"] / route["given_time_s"])
            print(
                f"| {n} | {statistics.median(took):.2f} / {max(took):.2f} "
                f"| {statistics.median(ordering):.2f} | {statistics.median(planning):.2f} "
                f"| {statistics.median(first):.2f} | {statistics.mean(saved):.1f} |",
                flush=True,
            )
    finally:
        service.close()
    print(f"\nbench ran {time.perf_counter() - began:.0f} s")


if __name__ == "__main__":
    main()
