"""Plans by content hash: the plan the operator previewed is the plan the drive runs.

Plans are kept in a small LRU cache keyed by ``plan_id`` (the hash of mission
and robot), bounded by a count and by the bytes of the plans' arrays: seven requests of
183 bytes each once planned 2.6 GB into a cache bounded by count alone. A mission whose
plan alone would exceed the bytes is refused before it is planned. An evicted plan can be
planned again from its mission and gives the same id and arrays, because planning is
deterministic.
"""

from __future__ import annotations

import csv
import io
import threading
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import numpy as np

from app.errors import InvalidFieldError, NotFoundError
from app.plans.ordering import (
    OrderingJob,
    PlanProgress,
    Progress,
    RouteCache,
    as_given_route,
    check_order_request,
)
from app.plans.workers import PlanWorkers
from cdpr_core import PLAN_BYTES_PER_SAMPLE, Mission, Plan, Plant, RobotConfig, Station, plan_id_for
from cdpr_core.routing import reordered_mission

SAMPLE_COLUMNS = (
    "t_s", "x_mm", "y_mm", "vx_mm_s", "vy_mm_s",
    "L1_mm", "L2_mm", "L3_mm", "L4_mm", "L2_speed_mm_s", "L3_speed_mm_s",
    "T2_n", "T3_n", "segment",
)  # fmt: skip


class PlanService:
    """Plans missions on the installation's robot and remembers the last few plans."""

    def __init__(
        self,
        robot: RobotConfig,
        cache_size: int = 16,
        workers: PlanWorkers | None = None,
        cache_bytes: int = 500_000_000,
        plant: Callable[[], Plant | None] = lambda: None,
    ) -> None:
        self.robot = robot
        # The plant at the frame's current station, read at each plan: a plan is made for
        # the station the frame stands at when it is planned, and says so.
        self.plant = plant
        self.workers = workers or PlanWorkers(robot, workers=0)
        self._cache: OrderedDict[str, Plan] = OrderedDict()
        self._size = cache_size
        self.max_bytes = cache_bytes
        self.cached_bytes = 0
        # The longest plan that fits the cache alone; the planner refuses longer ones
        # before it allocates their arrays.
        self.max_samples = max(1, cache_bytes // PLAN_BYTES_PER_SAMPLE)
        self._lock = threading.Lock()
        self.progress = PlanProgress()  # fastest orders being sought, for REST and the scene
        self._routes = RouteCache()
        self._plan_routes = RouteCache()  # the route each recent plan was made in

    def plan(self, mission: Mission) -> Plan:
        """Plan (or fetch the cached plan of) ``mission``; PlanningError when infeasible."""
        plant = self.plant()
        cached = self._cached(mission, plant)
        if cached is not None:
            return cached
        plan = self.workers.plan(mission, self.max_samples, plant)
        self.remember(plan)
        return plan

    async def plan_async(self, mission: Mission) -> Plan:
        """``plan`` for the event loop: no request thread waits while the worker plans."""
        plant = self.plant()
        cached = self._cached(mission, plant)
        if cached is not None:
            return cached
        plan = await self.workers.plan_async(mission, self.max_samples, plant)
        self.remember(plan)
        return plan

    # The order is part of what a plan is cached by: a fastest route is remembered by the
    # mission as given and (closed), and its plan by the reordered mission's own plan_id.

    def plan_ordered(
        self,
        mission: Mission,
        order: str = "as_given",
        closed: bool = False,
        on_progress: Progress | None = None,
    ) -> tuple[Plan, dict[str, Any]]:
        """The plan of ``mission`` in ``order`` ("as_given" or "fastest") and the route:
        ``order`` (indices into the given waypoints), ``time_saved_s`` and the rest of
        RouteResult.to_dict(). InputError (422) for a bad order request. ``on_progress``
        hears the fraction done while a fastest order is sought (as ``progress`` does)."""
        check_order_request(mission, order, closed)
        if order == "as_given":
            plan = self.plan(mission)
            return self._told(plan, as_given_route(mission, plan))
        key = (plan_id_for(mission, self.robot, self._station()), closed)
        route = self._routes.get(key)
        if route is not None:
            return self._told(self.plan(reordered_mission(mission, route["order"])), route)
        job = self.progress.begin(mission)
        try:
            plan, found = self.workers.plan_ordered(
                mission, self.max_samples, closed, self._hearing(job, on_progress), self.plant()
            )
        finally:
            self.progress.end(job)
        return self._keep_route(key, plan, found)

    async def plan_ordered_async(
        self, mission: Mission, order: str = "as_given", closed: bool = False
    ) -> tuple[Plan, dict[str, Any]]:
        """``plan_ordered`` for the event loop."""
        check_order_request(mission, order, closed)
        if order == "as_given":
            plan = await self.plan_async(mission)
            return self._told(plan, as_given_route(mission, plan))
        key = (plan_id_for(mission, self.robot, self._station()), closed)
        route = self._routes.get(key)
        if route is not None:
            reordered = reordered_mission(mission, route["order"])
            return self._told(await self.plan_async(reordered), route)
        job = self.progress.begin(mission)
        try:
            plan, found = await self.workers.plan_ordered_async(
                mission, self.max_samples, closed, self._hearing(job, None), self.plant()
            )
        finally:
            self.progress.end(job)
        return self._keep_route(key, plan, found)

    def _hearing(self, job: OrderingJob, also: Progress | None) -> Progress:
        def heard(fraction: float) -> None:
            self.progress.update(job, fraction)
            if also is not None:
                also(fraction)

        return heard

    def _keep_route(
        self, key: tuple[str, bool], plan: Plan, route: dict[str, Any] | None
    ) -> tuple[Plan, dict[str, Any]]:
        assert route is not None  # the worker orders whenever closed is given
        self.remember(plan)
        self._routes.put(key, route)
        return self._told(plan, route)

    def _told(self, plan: Plan, route: dict[str, Any]) -> tuple[Plan, dict[str, Any]]:
        self._plan_routes.put(plan.plan_id, route)
        return plan, route

    def route_of(self, plan_id: str) -> dict[str, Any] | None:
        """The route the plan ``plan_id`` was last asked for in (None: not known)."""
        return self._plan_routes.get(plan_id)

    def close(self) -> None:
        self.workers.close()

    def remember(self, plan: Plan) -> None:
        """Keep ``plan``, evicting the least recently used until count and bytes fit. The
        newest plan is always kept, even alone over the bytes (the planner refuses to make
        such a plan, but a caller may hand one in), so that its dispatch finds it."""
        with self._lock:
            old = self._cache.pop(plan.plan_id, None)
            if old is not None:
                self.cached_bytes -= plan_nbytes(old)
            self._cache[plan.plan_id] = plan
            self.cached_bytes += plan_nbytes(plan)
            while len(self._cache) > 1 and (
                len(self._cache) > self._size or self.cached_bytes > self.max_bytes
            ):
                _, evicted = self._cache.popitem(last=False)
                self.cached_bytes -= plan_nbytes(evicted)

    def _station(self) -> Station | None:
        plant = self.plant()
        return None if plant is None else plant.station

    def _cached(self, mission: Mission, plant: Plant | None) -> Plan | None:
        # Planning is deterministic: the same mission on the same robot at the same station
        # is the same plan.
        station = None if plant is None else plant.station
        return self._touch(plan_id_for(mission, self.robot, station))

    def _touch(self, plan_id: str) -> Plan | None:
        with self._lock:
            plan = self._cache.get(plan_id)
            if plan is not None:
                self._cache.move_to_end(plan_id)
        return plan

    def get(self, plan_id: str) -> Plan:
        plan = self._touch(plan_id)
        if plan is None:
            raise NotFoundError(
                f"no plan with id '{plan_id}' is held: plans live in the console's memory, "
                f"for the last {self._size} missions planned ({self.max_bytes / 1e6:,.0f} MB "
                "at most), and a restart of the console forgets them all. POST /api/v1/plans "
                "with its mission plans it again, under the same id"
            )
        return plan


def plan_nbytes(plan: Plan) -> int:
    """Bytes of the plan's arrays: what holding it costs, about 184 bytes a sample."""
    return sum(v.nbytes for v in vars(plan).values() if isinstance(v, np.ndarray))


def decimated_samples(plan: Plan, rate_hz: float) -> dict[str, Any]:
    """Columns of every k-th sample (k = control rate / rate_hz), always with the last one."""
    if not np.isfinite(rate_hz) or rate_hz <= 0 or rate_hz > plan.control_rate_hz:
        raise InvalidFieldError(
            f"rate_hz must be above 0 and at most the control rate {plan.control_rate_hz:g} Hz",
            field="rate_hz",
        )
    step = max(1, round(plan.control_rate_hz / rate_hz))
    idx = np.arange(0, plan.t_s.size, step)
    if idx[-1] != plan.t_s.size - 1:
        idx = np.append(idx, plan.t_s.size - 1)
    columns = [
        plan.t_s[idx],
        plan.position_mm[idx, 0], plan.position_mm[idx, 1],
        plan.velocity_mm_s[idx, 0], plan.velocity_mm_s[idx, 1],
        *(plan.cable_length_mm[idx, i] for i in range(4)),
        plan.cable_speed_mm_s[idx, 1], plan.cable_speed_mm_s[idx, 2],
        plan.tension_n[idx, 0], plan.tension_n[idx, 1],
        plan.segment_index[idx],
    ]  # fmt: skip
    return {
        "plan_id": plan.plan_id,
        "rate_hz": plan.control_rate_hz / step,
        "n_samples": int(idx.size),
        "columns": list(SAMPLE_COLUMNS),
        "data": {name: col.tolist() for name, col in zip(SAMPLE_COLUMNS, columns, strict=True)},
    }


def samples_csv(samples: dict[str, Any]) -> str:
    """The decimated samples as CSV: a header of the column names, one row a sample.

    Every cell is a number (floats as repr, the shortest that reads back the same), so no
    cell can start a spreadsheet formula; findings' exports guard their text cells."""
    names = samples["columns"]
    cols = [samples["data"][n] for n in names]
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(names)
    writer.writerows(zip(*cols, strict=True))
    return out.getvalue()
