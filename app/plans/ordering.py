"""The visiting order of a plan request: as given, or the fastest (cdpr_core.routing).

A fastest order is found in the plan worker (``order_fastest``, called there before the
plan), because 50 ``time_optimal`` defects take seconds of numpy work. Its progress comes
back over the worker's pipe into a ``PlanProgress`` that REST (``GET /plans/progress``)
and the scene read. The route of a mission is remembered by (mission, closed), so the
same request asks the worker for the ordering once; its plan is then the plan of the
reordered mission, cached by that mission's own plan_id like any other.
"""

from __future__ import annotations

import itertools
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Any, Literal

from cdpr_core import InputError, Mission, Plan, RobotConfig
from cdpr_core.routing import MAX_FASTEST_DEFECTS, fastest_order, reordered_mission

Order = Literal["as_given", "fastest"]
ORDERS: tuple[str, ...] = ("as_given", "fastest")
Progress = Callable[[float], None]
ROUTES_KEPT = 64
_PROGRESS_EVERY_S = 0.05  # the worker sends progress at most this often over its pipe


def check_order_request(mission: Mission, order: str, closed: bool) -> None:
    """Refuse before any work: an unknown order, ``closed`` without ``fastest``, or more
    defects than the fastest order takes (InputError, a 422 naming the field)."""
    if order not in ORDERS:
        raise InputError(f"must be one of {', '.join(ORDERS)}, got {order!r}", "order")
    if closed and order != "fastest":
        raise InputError("a closed route is an option of order 'fastest' only", "closed")
    n_defects = len(mission.waypoints) - 1
    if order == "fastest" and n_defects > MAX_FASTEST_DEFECTS:
        raise InputError(
            f"order 'fastest' takes at most {MAX_FASTEST_DEFECTS} defects after the start, "
            f"got {n_defects}: split the mission, or plan it with order 'as_given'",
            "waypoints",
        )


def order_fastest(
    mission: Mission, robot: RobotConfig, closed: bool, progress: Progress | None = None
) -> tuple[Mission, dict[str, Any]]:
    """The mission in its fastest order and the route's figures (RouteResult.to_dict, and
    ``ordering_s``: the wall time of the matrix and the search)."""
    route = fastest_order(mission, robot, closed=closed, progress=progress)
    figures = {**route.to_dict(), "ordering_s": route.matrix_s + route.search_s}
    return reordered_mission(mission, route.order), figures


def as_given_route(mission: Mission, plan: Plan) -> dict[str, Any]:
    """What a plan in the given order reports: every index in turn, nothing saved."""
    return {
        "order": list(range(len(mission.waypoints))),
        "closed": False,
        "method": "as_given",
        "given_time_s": plan.duration_s,
        "time_s": plan.duration_s,
        "time_saved_s": 0.0,
    }


def throttled(send: Callable[[float], None]) -> Progress:
    """``send`` at most every _PROGRESS_EVERY_S (and always for the end): a local search
    reports often, and every report crosses a pipe."""
    last = [0.0]

    def report(fraction: float) -> None:
        now = time.monotonic()
        if fraction >= 1.0 or now - last[0] >= _PROGRESS_EVERY_S:
            last[0] = now
            send(fraction)

    return report


@dataclass
class OrderingJob:
    """One fastest-order request in progress."""

    job_id: int
    mission_name: str
    n_defects: int
    started_s: float
    fraction: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "job_id": self.job_id,
            "mission_name": self.mission_name,
            "n_defects": self.n_defects,
            "fraction": self.fraction,
            "elapsed_s": time.monotonic() - self.started_s,
        }


class PlanProgress:
    """The fastest-order requests being worked on, with how far each has come."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._jobs: dict[int, OrderingJob] = {}
        self._ids = itertools.count(1)

    def begin(self, mission: Mission) -> OrderingJob:
        job = OrderingJob(
            next(self._ids), mission.name, len(mission.waypoints) - 1, time.monotonic()
        )
        with self._lock:
            self._jobs[job.job_id] = job
        return job

    def update(self, job: OrderingJob, fraction: float) -> None:
        with self._lock:
            job.fraction = max(job.fraction, min(max(float(fraction), 0.0), 1.0))

    def end(self, job: OrderingJob) -> None:
        with self._lock:
            self._jobs.pop(job.job_id, None)

    def jobs(self) -> list[dict[str, Any]]:
        with self._lock:
            return [job.to_dict() for job in self._jobs.values()]


class RouteCache:
    """Routes by a key: (plan_id of the mission as given, closed) for the ordering, or
    the plan_id of the plan made (for GET /plans/{id}); the last ROUTES_KEPT."""

    def __init__(self, size: int = ROUTES_KEPT) -> None:
        self._lock = threading.Lock()
        self._routes: OrderedDict[Hashable, dict[str, Any]] = OrderedDict()
        self._size = size

    def get(self, key: Hashable) -> dict[str, Any] | None:
        with self._lock:
            route = self._routes.get(key)
            if route is not None:
                self._routes.move_to_end(key)
            return route

    def put(self, key: Hashable, route: dict[str, Any]) -> None:
        with self._lock:
            self._routes[key] = route
            self._routes.move_to_end(key)
            while len(self._routes) > self._size:
                self._routes.popitem(last=False)
