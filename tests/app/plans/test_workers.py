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
from app.plans.settle_choice import compare_request
from app.plans.workers import WorkerStoppedError
from cdpr_core import InputError, Mission, PlanningError, RobotConfig, plan_mission
from cdpr_core.settle_options import fastest_to_sharp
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


def test_a_worker_plan_comes_with_its_summary_and_settle_computed_in_the_worker(
    workers: PlanWorkers,
) -> None:
    there = workers.plan(PAPER)
    assert {"settle", "_summary"} <= set(vars(there))  # carried over: none computed here
    assert there.summary()["settle"] == plan_mission(PAPER, ROBOT).summary()["settle"]


def test_the_settle_comparison_runs_in_the_worker_as_in_process(workers: PlanWorkers) -> None:
    """The dozen plans of "fastest to a sharp picture" stay off the console's interpreter."""
    plan = plan_mission(mission([(600, 800), (900, 900), (1200, 800)]), ROBOT)
    request = compare_request(plan)
    there = workers.compare(request)
    assert there == fastest_to_sharp(request.mission, ROBOT, request.this_plan_s)
    assert there["compared"] is True and there["this_plan_s"] == request.this_plan_s
    assert {(o["kind"], o["shaping"]) for o in there["options"]} >= {("trapezoid", "zv")}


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


def grid(n_waypoints: int) -> Mission:
    """A raster of short moves without dwells: about 540 samples per waypoint."""
    return Mission.model_validate(
        {
            "name": "worker raster",
            "waypoints": [
                {"x_mm": 300 + (i % 50) * 20.0, "y_mm": 300 + (i // 50) * 10.0, "dwell_s": 0}
                for i in range(n_waypoints)
            ],
            "profile": {"kind": "trapezoid", "v_max_mm_s": 200.0, "a_max_mm_s2": 400.0},
        }
    )


def cpu_ticks(pid: int) -> int:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])  # utime + stime


class Attempt:
    """``pool.plan(mission)`` on a thread of its own; ``outcome`` the plan or the error."""

    def __init__(self, pool: PlanWorkers, mission: Mission) -> None:
        self.outcome: object = None
        self._thread = threading.Thread(target=self._run, args=(pool, mission))
        self._thread.start()

    def _run(self, pool: PlanWorkers, mission: Mission) -> None:
        try:
            self.outcome = pool.plan(mission)
        except BaseException as exc:  # noqa: BLE001  (checked by the test)
            self.outcome = exc

    def result(self) -> object:
        self._thread.join(timeout=60)  # a guard against a hang, not a speed figure
        assert not self._thread.is_alive(), "the plan was never answered"
        return self.outcome


def wait_for(condition: object, what: str) -> None:
    import time

    deadline = time.monotonic() + 60
    while not condition():  # type: ignore[operator]
        assert time.monotonic() < deadline, f"never saw {what}"
        time.sleep(0.005)


def assert_stopped_in_words(outcome: object) -> None:
    assert isinstance(outcome, WorkerStoppedError), outcome
    assert outcome.status == 503
    assert "stopped while planning this mission" in outcome.detail
    assert "try again" in outcome.detail


def test_a_worker_killed_while_planning_fails_its_plan_in_words_and_the_next_plan_works() -> None:
    pool = PlanWorkers(ROBOT, workers=1)
    try:
        (worker,) = started_worker(pool)
        idle_ticks = cpu_ticks(worker.pid or 0)
        attempt = Attempt(pool, grid(1500))  # about a second of planning
        # Half a second of CPU after the mission arrived: the worker has taken it and plans.
        wait_for(lambda: cpu_ticks(worker.pid or 0) > idle_ticks + 50, "the worker planning")
        os.kill(worker.pid or 0, signal.SIGKILL)
        assert_stopped_in_words(attempt.result())
        assert pool.plan(PAPER).duration_s == pytest.approx(38.658, abs=1e-3)
        assert worker not in multiprocessing.active_children()  # reaped, not a zombie
    finally:
        pool.close()


def test_a_worker_killed_while_handing_over_a_big_plan_fails_it_and_leaves_no_file() -> None:
    # The worker holds its reply for a minute once its result file exists; the kill comes
    # while that file is being written or just after: either way before the reply.
    pool = PlanWorkers(ROBOT, workers=1)
    try:
        (worker,) = started_worker(pool)
        folder = pool.folder()
        pool.hold_result_s = 60.0
        attempt = Attempt(pool, grid(1000))  # about 100 MB of arrays
        wait_for(lambda: any(folder.glob("*.plan")), "the result file")
        os.kill(worker.pid or 0, signal.SIGKILL)
        assert_stopped_in_words(attempt.result())
        assert list(folder.iterdir()) == [], "the dead worker's result file was left behind"
        pool.hold_result_s = 0.0  # the next worker replies at once
        big = pool.plan(grid(1000))
        assert big.t_s.size > 500_000
        np.testing.assert_array_equal(
            big.cable_length_mm, plan_mission(grid(1000), ROBOT).cable_length_mm
        )
        assert list(folder.iterdir()) == []  # read, then removed
    finally:
        pool.close()
    assert not folder.exists()


def test_a_worker_that_died_between_plans_is_replaced_without_an_error() -> None:
    pool = PlanWorkers(ROBOT, workers=1)
    try:
        for _ in range(3):  # the issue saw a 503 in 2 of 6 trials (the race is gone: see below)
            (worker,) = started_worker(pool)
            os.kill(worker.pid or 0, signal.SIGKILL)
            assert pool.plan(PAPER).duration_s == pytest.approx(38.658, abs=1e-3)
            assert worker not in multiprocessing.active_children()
            pool.close()
    finally:
        pool.close()


def test_a_worker_killed_before_it_reads_the_mission_is_replaced_without_an_error() -> None:
    pool = PlanWorkers(ROBOT, workers=1)
    try:
        (worker,) = started_worker(pool)
        os.kill(worker.pid or 0, signal.SIGKILL)  # not reaped yet: it may still look alive
        assert pool.plan(grid(20)).t_s.size > 1000
    finally:
        pool.close()


def test_close_stops_a_busy_worker_and_fails_its_plan_in_words() -> None:
    pool = PlanWorkers(ROBOT, workers=1)
    (worker,) = started_worker(pool)
    pool.hold_result_s = 60.0
    attempt = Attempt(pool, grid(50))
    wait_for(lambda: any(pool.folder().glob("*.plan")), "the result file")
    closer = threading.Thread(target=pool.close)
    closer.start()
    closer.join(timeout=30)  # a guard against a hang, not a speed figure
    assert not closer.is_alive(), "close() hung on a busy worker"
    assert_stopped_in_words(attempt.result())
    assert worker not in multiprocessing.active_children()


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


def test_a_result_folder_left_by_a_killed_console_is_removed_at_the_next_start() -> None:
    import subprocess
    import sys
    import tempfile

    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    stale = Path(tempfile.gettempdir()) / f"cdpr-plans-{int(gone.stdout)}-left"
    stale.mkdir()
    (stale / "job0.plan").write_bytes(b"half a plan")
    pool = PlanWorkers(ROBOT, workers=1)
    try:
        folder = pool.folder()
        assert not stale.exists()
        assert folder.stat().st_mode & 0o777 == 0o700  # no other user reads or plants plans
    finally:
        pool.close()
