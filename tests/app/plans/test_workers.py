"""Planning in a worker process gives the plan, and the errors, of planning in-process."""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from app.plans import PlanService, PlanWorkers
from app.plans.workers import WorkerStoppedError
from cdpr_core import InputError, Mission, PlanningError, RobotConfig, plan_mission
from tests.conftest import MISSIONS, ROOT

ROBOT = RobotConfig.load(MISSIONS / "robot.json")
PAPER = Mission.load(MISSIONS / "paper_example.json")


def mission(points: list[tuple[float, float]], v_max_mm_s: float = 200.0) -> Mission:
    return Mission.model_validate(
        {
            "name": "worker test",
            "waypoints": [{"x_mm": x, "y_mm": y, "dwell_s": 0.5} for x, y in points],
            "profile": {"kind": "trapezoid", "v_max_mm_s": v_max_mm_s, "a_max_mm_s2": 400.0},
        }
    )


def started_worker(pool: PlanWorkers) -> list[multiprocessing.process.BaseProcess]:
    """The processes ``pool`` started for its first plan."""
    before = set(multiprocessing.active_children())
    pool.plan(PAPER)
    return [p for p in multiprocessing.active_children() if p not in before]


@pytest.fixture(scope="module")
def workers() -> Iterator[PlanWorkers]:
    pool = PlanWorkers(ROBOT, workers=1)
    yield pool
    pool.close()


def test_a_worker_plan_is_the_in_process_plan(workers: PlanWorkers) -> None:
    here = plan_mission(PAPER, ROBOT)
    there = workers.plan(PAPER)
    assert there.plan_id == here.plan_id
    assert there.duration_s == here.duration_s
    for name in ("t_s", "position_mm", "cable_length_mm", "tension_n", "segment_index"):
        np.testing.assert_array_equal(getattr(there, name), getattr(here, name))
    assert [s.to_dict() for s in there.segments] == [s.to_dict() for s in here.segments]
    assert there.mission == PAPER


def test_an_infeasible_mission_raises_every_violation_with_its_plan(workers: PlanWorkers) -> None:
    fast = mission([(400, 900), (1600, 900)], v_max_mm_s=900.0)  # winches top out at 300 mm/s
    with pytest.raises(PlanningError) as here:
        plan_mission(fast, ROBOT)
    with pytest.raises(PlanningError) as there:
        workers.plan(fast)
    assert there.value.violations == here.value.violations
    assert str(there.value) == str(here.value)
    assert there.value.plan is not None
    assert there.value.plan.plan_id == here.value.plan.plan_id  # type: ignore[union-attr]


def test_bad_input_raises_in_words_from_the_worker(workers: PlanWorkers) -> None:
    crawl = mission([(400, 900), (1600, 900)], v_max_mm_s=1e-9)  # centuries of samples
    with pytest.raises(InputError) as here:
        plan_mission(crawl, ROBOT)
    with pytest.raises(InputError) as there:
        workers.plan(crawl)
    assert str(there.value) == str(here.value)
    assert there.value.field == here.value.field


def test_a_killed_worker_fails_its_plan_in_words_and_the_next_plan_works() -> None:
    pool = PlanWorkers(ROBOT, workers=1)
    try:
        (worker,) = started_worker(pool)
        long_walk = mission([(300 + (i % 2) * 1400, 300 + i * 10) for i in range(120)])
        failure: list[BaseException] = []

        def plan_long() -> None:
            try:
                pool.plan(long_walk)
            except BaseException as exc:  # noqa: BLE001  (checked below)
                failure.append(exc)

        planner = threading.Thread(target=plan_long)
        planner.start()
        os.kill(worker.pid or 0, signal.SIGKILL)
        planner.join(timeout=30)
        assert len(failure) == 1 and isinstance(failure[0], WorkerStoppedError)
        assert failure[0].status == 503
        assert "try again" in failure[0].detail
        assert pool.plan(PAPER).duration_s == pytest.approx(38.658, abs=1e-3)
    finally:
        pool.close()


def test_a_worker_that_died_between_plans_is_replaced_without_an_error() -> None:
    pool = PlanWorkers(ROBOT, workers=1)
    try:
        (worker,) = started_worker(pool)
        os.kill(worker.pid or 0, signal.SIGKILL)
        worker.join(timeout=10)
        # The pool notices the death at once or at the next submission; either way the
        # next mission is planned, by a new worker (or, at worst, refused in words).
        try:
            plan = pool.plan(PAPER)
        except WorkerStoppedError:
            plan = pool.plan(PAPER)
        assert plan.duration_s == pytest.approx(38.658, abs=1e-3)
        assert worker not in multiprocessing.active_children()
    finally:
        pool.close()


def test_the_service_plans_a_mission_once_and_keeps_it() -> None:
    service = PlanService(ROBOT, cache_size=2)
    first = service.plan(PAPER)
    assert service.plan(PAPER) is first  # deterministic: a second plan would be identical
    assert service.get(first.plan_id) is first
    service.plan(mission([(400, 900), (600, 900)]))
    service.plan(mission([(400, 900), (700, 900)]))  # evicts the paper's plan
    again = service.plan(PAPER)
    assert again is not first and again.plan_id == first.plan_id


ORPHAN_SCRIPT = """
import multiprocessing, os, signal, sys
from pathlib import Path
from app.plans import PlanWorkers
from cdpr_core import Mission, RobotConfig
root = Path(sys.argv[1])
pool = PlanWorkers(RobotConfig.load(root / "missions" / "robot.json"), workers=1)
pool.plan(Mission.load(root / "missions" / "paper_example.json"))
print(*(p.pid for p in multiprocessing.active_children()), flush=True)
os.kill(os.getpid(), signal.SIGKILL)  # no shutdown: the way a crash ends the console
"""


def test_a_worker_ends_when_the_console_is_killed() -> None:
    import subprocess
    import sys
    import time

    done = subprocess.run(
        [sys.executable, "-c", ORPHAN_SCRIPT, str(ROOT)],
        capture_output=True, text=True, timeout=60, cwd=ROOT,
    )  # fmt: skip
    assert done.returncode == -signal.SIGKILL, done.stderr
    pids = [int(p) for p in done.stdout.split()]
    assert len(pids) == 1

    def alive(pid: int) -> bool:  # a zombie (state Z) has ended; only its reaping is left
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
        except FileNotFoundError:
            return False
        return stat.rsplit(")", 1)[1].split()[0] != "Z"

    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and alive(pids[0]):
        time.sleep(0.1)
    assert not alive(pids[0]), "the planning worker outlived its console"


def test_plan_async_needs_no_request_thread(workers: PlanWorkers) -> None:
    """The only request thread is busy, yet a plan from the worker arrives: a request
    waiting for its plan holds no thread (the console runs few, CDPR_REQUEST_THREADS)."""
    import anyio
    import anyio.to_thread

    async def scenario() -> float:
        anyio.to_thread.current_default_thread_limiter().total_tokens = 1
        release = threading.Event()
        async with anyio.create_task_group() as tasks:
            tasks.start_soon(anyio.to_thread.run_sync, release.wait)  # takes the one token
            await anyio.sleep(0.05)
            try:
                with anyio.fail_after(30):
                    plan = await workers.plan_async(PAPER)
            finally:
                release.set()
        return plan.duration_s

    assert anyio.run(scenario) == pytest.approx(38.658, abs=1e-3)


def test_plan_async_raises_what_plan_raises(workers: PlanWorkers) -> None:
    import anyio

    fast = mission([(400, 900), (1600, 900)], v_max_mm_s=900.0)
    with pytest.raises(PlanningError) as caught:
        anyio.run(workers.plan_async, fast)
    assert caught.value.violations and caught.value.plan is not None
    in_thread = PlanWorkers(ROBOT, workers=0)
    with pytest.raises(PlanningError) as here:
        anyio.run(in_thread.plan_async, fast)
    assert here.value.violations == caught.value.violations
