"""The planning worker under kills and the plan cache under big plans (issue 19).

``python bench/plan_workers.py kills [--trials 20]``: each trial plans a ~1,000-waypoint
raster (about 100 MB of arrays) and SIGKILLs the worker after a random delay, from before
the mission arrives to after the reply; then it plans again. It counts the outcomes (plan,
503 in words, anything else), plans that were never answered, and the worst time
``close()`` took afterwards. Before issue 19, a kill during the reply left that plan and
every later one unanswered.

``python bench/plan_workers.py memory [--plans 7] [--cache-mb 500]``: plans ``--plans``
different missions of about 1.99 M samples each (the issue's seven 183-byte requests) and
prints the console process's resident memory and the cache's bytes after each. Before
issue 19 the count-bounded cache took the console from 79 MB to 2.6 GB.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import threading
import time
from collections import Counter
from pathlib import Path

from app.errors import WorkerStoppedError
from app.plans import PlanService, PlanWorkers
from cdpr_core import Mission, RobotConfig

ROOT = Path(__file__).resolve().parents[1]
ROBOT = RobotConfig.load(ROOT / "missions" / "robot.json")


def raster(n_waypoints: int, shift_mm: float = 0.0) -> Mission:
    return Mission.model_validate(
        {
            "name": "bench raster",
            "waypoints": [
                {"x_mm": 300 + shift_mm + (i % 50) * 20.0, "y_mm": 300 + (i // 50) * 10.0}
                for i in range(n_waypoints)
            ],
            "profile": {"kind": "trapezoid", "v_max_mm_s": 200.0, "a_max_mm_s2": 400.0},
        }
    )


def long_walk(shift_mm: float) -> Mission:
    """Two waypoints and a long dwell: about 1.99 M samples at 1 kHz, 366 MB of plan."""
    return Mission.model_validate(
        {
            "name": "bench long",
            "waypoints": [
                {"x_mm": 400 + shift_mm, "y_mm": 900, "dwell_s": 994.0},
                {"x_mm": 1600, "y_mm": 900, "dwell_s": 990.0},
            ],
            "profile": {"kind": "trapezoid", "v_max_mm_s": 200.0, "a_max_mm_s2": 400.0},
        }
    )


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def kills(trials: int, seed: int) -> None:
    rng = random.Random(seed)
    outcomes: Counter[str] = Counter()
    unanswered = 0
    worst_close_s = 0.0
    big = raster(1000)
    for _ in range(trials):
        pool = PlanWorkers(ROBOT, workers=1)
        pool.plan(raster(5))  # started
        (worker,) = [p for p in pool._all if p.process is not None]
        pid = worker.process.pid  # type: ignore[union-attr]
        result: list[str] = []

        def plan(pool: PlanWorkers = pool, result: list[str] = result) -> None:
            try:
                pool.plan(big)
                result.append("plan")
            except WorkerStoppedError as exc:
                result.append("503 in words" if "try again" in exc.detail else "503")
            except Exception as exc:  # noqa: BLE001  (counted)
                result.append(type(exc).__name__)

        thread = threading.Thread(target=plan, daemon=True)
        thread.start()
        time.sleep(rng.uniform(0.0, 2.5))  # planning and handing over take about 1 s
        os.kill(pid or 0, signal.SIGKILL)
        thread.join(timeout=60)
        if thread.is_alive():
            unanswered += 1
        else:
            outcomes[result[0]] += 1
            again = pool.plan(raster(5))
            outcomes["next plan ok" if again.t_s.size > 0 else "next plan bad"] += 1
        started = time.monotonic()
        pool.close()
        worst_close_s = max(worst_close_s, time.monotonic() - started)
    print(f"{trials} kills: {dict(outcomes)}; never answered: {unanswered}; "
          f"slowest close(): {worst_close_s:.2f} s")  # fmt: skip


def memory(plans: int, cache_mb: float) -> None:
    service = PlanService(
        ROBOT, cache_size=16, workers=PlanWorkers(ROBOT, 1), cache_bytes=int(cache_mb * 1e6)
    )
    print(f"start: {rss_mb():.0f} MB resident")
    try:
        for i in range(plans):
            plan = service.plan(long_walk(shift_mm=float(i)))
            print(f"plan {i + 1}: {plan.t_s.size:,} samples; cache {service.cached_bytes / 1e6:.0f}"
                  f" MB in {len(service._cache)} plans; {rss_mb():.0f} MB resident")  # fmt: skip
            del plan
    finally:
        service.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    k = sub.add_parser("kills")
    k.add_argument("--trials", type=int, default=20)
    k.add_argument("--seed", type=int, default=19)
    m = sub.add_parser("memory")
    m.add_argument("--plans", type=int, default=7)
    m.add_argument("--cache-mb", type=float, default=500.0)
    args = parser.parse_args()
    if args.what == "kills":
        kills(args.trials, args.seed)
    else:
        memory(args.plans, args.cache_mb)


if __name__ == "__main__":
    main()
