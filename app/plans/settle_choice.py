"""Which profile kind and shaping reach a plan's last sharp picture first, once a plan.

cdpr_core/settle_options.py plans about a dozen variants (0.2 s for the paper's mission on
this machine), so the answer is kept per plan_id for the plans the console answers about
(POST /plans, GET /plans/{id}); missions over its waypoint bound are not compared.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Any

from cdpr_core import Plan
from cdpr_core.settle_options import fastest_to_sharp

KEPT = 64  # plans remembered (a few kB each)
_lock = threading.Lock()
_answers: OrderedDict[str, dict[str, Any]] = OrderedDict()


def fastest_for(plan: Plan) -> dict[str, Any]:
    """``fastest_to_sharp`` of ``plan``'s mission on its robot (its waypoints in frame form,
    so tube waypoints need no station), with this plan's own time to its last sharp picture."""
    with _lock:
        known = _answers.get(plan.plan_id)
        if known is not None:
            _answers.move_to_end(plan.plan_id)
            return known
    mission = plan.mission.model_copy(update={"waypoints": list(plan.waypoints)})
    own = plan.settle.time_to_last_sharp_s  # None: no dwell, no picture: the plan's end
    answer = fastest_to_sharp(mission, plan.robot, plan.duration_s if own is None else own)
    with _lock:
        _answers[plan.plan_id] = answer
        while len(_answers) > KEPT:
            _answers.popitem(last=False)
    return answer
