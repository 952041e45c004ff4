"""Planning in worker processes, off the console's interpreter.

A plan is 15..40 ms of numpy work in many small steps, each holding the GIL. In the
console's own process that delays every request and the realtime dispatcher loop
(measured in docs/load.md). A worker process plans instead; the console only sends the
mission, waits without the GIL and unpickles the arrays (about a millisecond).

Workers are spawned, not forked: the console runs threads (dispatcher, scene) that a
fork would copy mid-flight. They start on the first plan, so an app that never plans
never pays for one.
"""

from __future__ import annotations

import asyncio
import multiprocessing
import os
import signal
import threading
import time
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

import anyio.to_thread

from app.errors import WorkerStoppedError
from cdpr_core import Mission, Plan, RobotConfig, plan_mission
from cdpr_core.allocator import tune_allocator

_robot: RobotConfig | None = None  # the worker process's robot, set once by _start_worker
_PARENT_POLL_S = 0.5


def _start_worker(robot: RobotConfig) -> None:
    global _robot
    _robot = robot
    tune_allocator()  # the worker allocates the multi-MB arrays now
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C stops the console, which stops us
    threading.Thread(target=_exit_with_parent, args=(os.getppid(),), daemon=True).start()


def _exit_with_parent(parent_pid: int) -> None:
    """End this worker when the console dies without shutting it down (SIGKILL, OOM).

    The worker holds both ends of its task pipe, so it never sees end-of-file there, and
    a parent-death signal would fire when the request thread that started it exits.
    """
    while os.getppid() == parent_pid:
        time.sleep(_PARENT_POLL_S)
    os._exit(0)


def _plan_in_worker(mission: Mission) -> Plan:
    return plan_mission(mission, _robot)


class PlanWorkers:
    """Plans missions on ``robot`` in ``workers`` processes (0: in the calling thread)."""

    def __init__(self, robot: RobotConfig, workers: int = 1) -> None:
        self.robot = robot
        self.workers = workers
        self._executor: Executor | None = None
        self._lock = threading.Lock()

    def plan(self, mission: Mission) -> Plan:
        """The plan of ``mission``; PlanningError (carrying the plan) when it is infeasible."""
        if self.workers == 0:
            return plan_mission(mission, self.robot)
        executor, future = self._submit_once_more_if_broken(mission)
        try:
            return future.result()
        except BrokenProcessPool as exc:
            raise self._stopped(executor) from exc

    async def plan_async(self, mission: Mission) -> Plan:
        """``plan`` for the event loop: waits for the worker without holding a thread."""
        if self.workers == 0:
            return await anyio.to_thread.run_sync(plan_mission, mission, self.robot)
        executor, future = self._submit_once_more_if_broken(mission)
        try:
            return await asyncio.wrap_future(future)
        except BrokenProcessPool as exc:
            raise self._stopped(executor) from exc

    def close(self) -> None:
        with self._lock:
            executor, self._executor = self._executor, None
        if executor is not None:
            executor.shutdown(wait=True, cancel_futures=True)

    def _submit_once_more_if_broken(self, mission: Mission) -> tuple[Executor, Future[Plan]]:
        try:
            return self._submit(mission)
        except BrokenProcessPool:  # a worker died between plans: this mission was not lost
            return self._submit(mission)

    def _stopped(self, executor: Executor) -> WorkerStoppedError:
        self._discard(executor)
        return WorkerStoppedError(
            "the planning worker process stopped while planning this mission (killed, "
            "or out of memory); a new one starts with the next request: try again"
        )

    def _submit(self, mission: Mission) -> tuple[Executor, Future[Plan]]:
        executor = self._running()
        try:
            return executor, executor.submit(_plan_in_worker, mission)
        except BrokenProcessPool:
            self._discard(executor)  # the next submission starts a fresh worker
            raise

    def _running(self) -> Executor:
        with self._lock:
            if self._executor is None:
                self._executor = ProcessPoolExecutor(
                    max_workers=self.workers,
                    mp_context=multiprocessing.get_context("spawn"),
                    initializer=_start_worker,
                    initargs=(self.robot,),
                )
            return self._executor

    def _discard(self, broken: Executor) -> None:
        with self._lock:
            if self._executor is broken:
                self._executor = None
        broken.shutdown(wait=False, cancel_futures=True)
