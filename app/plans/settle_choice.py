"""Which profile kind and shaping reach a plan's last sharp picture first, asked per plan.

cdpr_core/settle_options.py plans about a dozen variants (0.05 s for a two-stop mission,
0.2 s for the paper's on this machine): 10 to 50 times the plan itself. So it is not part
of every plan's answer but asked for (GET /plans/{id}/fastest-to-sharp, the scene's
"Compare profiles"), computed in a plan worker process and kept per plan_id; missions over
its waypoint bound are not compared and say why.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Any

from app.plans.workers import CompareRequest, PlanWorkers
from cdpr_core import Plan

KEPT = 64  # plans remembered (a few kB each)
_lock = threading.Lock()
_answers: OrderedDict[str, dict[str, Any]] = OrderedDict()


def compare_request(plan: Plan) -> CompareRequest:
    """The comparison for ``plan``: its mission with the waypoints in frame form (so tube
    waypoints need no station) and its own time to its last sharp picture."""
    mission = plan.mission.model_copy(update={"waypoints": list(plan.waypoints)})
    own = plan.settle.time_to_last_sharp_s  # None: no dwell, no picture: the plan's end
    return CompareRequest(mission, plan.duration_s if own is None else own)


def known(plan_id: str) -> dict[str, Any] | None:
    with _lock:
        answer = _answers.get(plan_id)
        if answer is not None:
            _answers.move_to_end(plan_id)
        return answer


def keep(plan_id: str, answer: dict[str, Any]) -> dict[str, Any]:
    with _lock:
        _answers[plan_id] = answer
        while len(_answers) > KEPT:
            _answers.popitem(last=False)
    return answer


def fastest_for(plan: Plan, workers: PlanWorkers) -> dict[str, Any]:
    """The comparison for ``plan`` (see the module docstring), from a worker or kept."""
    return known(plan.plan_id) or keep(plan.plan_id, workers.compare(compare_request(plan)))


async def fastest_for_async(plan: Plan, workers: PlanWorkers) -> dict[str, Any]:
    """``fastest_for`` for the event loop."""
    answer = known(plan.plan_id)
    if answer is None:
        answer = keep(plan.plan_id, await workers.compare_async(compare_request(plan)))
    return answer
