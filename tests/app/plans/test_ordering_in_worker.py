"""The fastest order found in the plan worker: its route, its progress, the plan's service."""

from __future__ import annotations

import numpy as np

from app.plans import PlanService, PlanWorkers
from cdpr_core import Mission, plan_mission
from cdpr_core.routing import fastest_order, reordered_mission
from tests.app.plans.test_workers import ROBOT


def _defects(n: int, seed: int = 3) -> Mission:
    """A start and ``n`` seeded defects in the middle of the wall, time_optimal."""
    rng = np.random.default_rng(seed)
    points = np.column_stack([rng.uniform(500, 1500, n + 1), rng.uniform(600, 1100, n + 1)])
    return Mission.model_validate(
        {
            "name": "ordering",
            "waypoints": [
                {"x_mm": float(x), "y_mm": float(y), "dwell_s": 0.2, "label": f"d{k}"}
                for k, (x, y) in enumerate(points)
            ],
            "profile": {"kind": "time_optimal"},
        }
    )


def test_the_worker_orders_as_in_process_and_reports_progress_up_to_the_end() -> None:
    mission = _defects(14)
    pool = PlanWorkers(ROBOT, workers=1)
    heard: list[float] = []
    try:
        plan, route = pool.plan_ordered(mission, closed=False, progress=heard.append)
    finally:
        pool.close()
    assert route is not None
    assert route["method"] == "local search" and route["order"][0] == 0
    assert sorted(route["order"]) == list(range(15))
    assert plan.plan_id == plan_mission(reordered_mission(mission, route["order"]), ROBOT).plan_id
    assert abs(plan.duration_s - route["time_s"]) < 1e-9
    assert route["time_saved_s"] >= 0
    assert heard and heard[-1] == 1.0 and heard == sorted(heard)
    # Exact below the limit: the same optimum as in process.
    small = _defects(6, seed=5)
    service = PlanService(ROBOT, workers=PlanWorkers(ROBOT, workers=1))
    try:
        _, route = service.plan_ordered(small, "fastest")
    finally:
        service.close()
    assert route["order"] == fastest_order(small, ROBOT).order
    assert service.progress.jobs() == []
