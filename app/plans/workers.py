"""Planning in worker processes, off the console's interpreter.

A plan is 15..40 ms of numpy work in many small steps, each holding the GIL. In the
console's own process that delays every request and the realtime dispatcher loop
(measured in docs/load.md). A worker process plans instead; the console only sends the
mission, waits without the GIL and reads the arrays back (app/plans/handover.py).

Each worker is a process of its own with a pipe, supervised here rather than by a
ProcessPoolExecutor: the console waits on the pipe and on the process's sentinel at once,
so a worker that dies at any moment (killed, out of memory) fails its plan in words at
once, and a worker found dead between plans is just replaced. A pool that lost a worker
mid-reply used to wait for the rest of the reply forever.

Workers are spawned, not forked: the console runs threads (dispatcher, scene) that a
fork would copy mid-flight. They start on the first plan, so an app that never plans
never pays for one.

``SupervisedWorker`` and ``serve_requests`` are that supervision alone, for any worker:
the camera's render worker (app/camera/worker.py) is one too.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import multiprocessing
import os
import queue
import shutil
import signal
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from multiprocessing.process import BaseProcess
from pathlib import Path
from typing import Any

import anyio.to_thread

from app.errors import WorkerStoppedError
from app.plans.handover import HandoverError, read_plan, result_folder, write_plan
from app.plans.ordering import Progress, order_fastest, throttled
from cdpr_core import Mission, Plan, PlanningError, Plant, RobotConfig, plan_mission
from cdpr_core.allocator import tune_allocator
from cdpr_core.settle_options import fastest_to_sharp
from cdpr_core.targets import resolve_waypoints

_PARENT_POLL_S = 0.5
_STOP_GRACE_S = 1.0  # close(): how long a worker may take to stop before it is killed
_STOPPED = (
    "the planning worker process stopped while planning this mission (killed, or out of "
    "memory); a new one starts with the next request: try again"
)


def start_worker() -> None:
    """What every supervised worker does first (plans here, camera renders too)."""
    tune_allocator()  # the worker allocates the multi-MB arrays now
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C stops the console, which stops us
    threading.Thread(target=_exit_with_parent, args=(os.getppid(),), daemon=True).start()


def _exit_with_parent(parent_pid: int) -> None:
    """End this worker when the console dies without shutting it down (SIGKILL, OOM).

    The pipe's end-of-file says so too, but only once the worker reads it, after the plan
    it is busy with; and a parent-death signal would fire when the request thread that
    started it exits.
    """
    while os.getppid() == parent_pid:
        time.sleep(_PARENT_POLL_S)
    os._exit(0)


Send = Callable[[tuple[str, Any]], None]


def serve_requests(conn: Connection, answer: Callable[[Any, Send], tuple[str, Any]]) -> None:
    """A worker's loop: a request in, "taken", then ``answer(request, send)`` out, until
    None or the console's end-of-file; ``send`` passes messages on the way ("progress",
    fraction). Every supervised worker speaks this to ``SupervisedWorker``."""
    while True:
        try:
            request = conn.recv()
        except EOFError:  # the console closed its end: it has gone
            return
        if request is None:
            return
        try:
            conn.send(("taken", None))  # from here a death is this request's failure
        except (OSError, EOFError):
            return
        reply = answer(request, conn.send)
        try:
            conn.send(reply)
        except (OSError, EOFError):
            return
        except Exception as exc:  # an error that does not pickle: say what it was
            conn.send(("error", RuntimeError(f"{type(exc).__name__}: {exc}")))


@dataclass(frozen=True)
class CompareRequest:
    """Which profile kind and shaping reach ``mission``'s last sharp picture first
    (cdpr_core/settle_options.py: a dozen plans, 0.05..0.2 s), beside ``this_plan_s``."""

    mission: Mission
    this_plan_s: float | None


def _serve(conn: Connection, robot: RobotConfig) -> None:
    """The planning worker: (result path, mission, max_samples, hold_s, closed, plant) in,
    ("progress", fraction) while a fastest order is sought, then a short reply out.
    ``closed`` None plans as given; True or False orders the defects fastest first (a
    closed or open route). The console names the path, so it knows what to delete."""
    start_worker()

    def answer(
        request: tuple[str, Mission, int | None, float, bool | None, Plant | None] | CompareRequest,
        send: Send,
    ) -> Any:
        if isinstance(request, CompareRequest):
            return _compare(request, robot)
        path, mission, max_samples, hold_s, closed, plant = request
        progress = throttled(lambda fraction: send(("progress", fraction)))
        return _answer(Path(path), mission, robot, max_samples, hold_s, closed, progress, plant)

    serve_requests(conn, answer)


def _answer(
    path: Path,
    mission: Mission,
    robot: RobotConfig,
    max_samples: int | None,
    hold_s: float,
    closed: bool | None = None,
    progress: Progress | None = None,
    plant: Plant | None = None,
) -> tuple[str, Any]:
    route = None
    try:
        plan, route = plan_in_order(mission, robot, max_samples, closed, progress, plant)
        kind = "plan"
    except PlanningError as exc:
        if exc.plan is None:
            return "error", exc
        plan, kind = exc.plan, "infeasible"
    except Exception as exc:  # noqa: BLE001  (re-raised in the console, as in-process)
        return "error", exc
    # Computed here and carried over with the arrays: not in the console's interpreter
    # (the summary holds the settle prediction, 11-17 ms for the paper's mission).
    _ = plan.summary()
    try:
        write_plan(plan, path)
    except OSError as exc:  # a full temp folder, say: the console reports it in words
        path.unlink(missing_ok=True)
        return "unsent", f"{exc.strerror or exc} ({path.parent})"
    if hold_s:  # test hook: a window in which the file exists and no reply has gone
        time.sleep(hold_s)
    return kind, route


def _compare(request: CompareRequest, robot: RobotConfig) -> tuple[str, Any]:
    try:
        return "compared", fastest_to_sharp(request.mission, robot, request.this_plan_s)
    except Exception as exc:  # noqa: BLE001  (re-raised in the console, as in-process)
        return "error", exc


def _compared(kind: str, value: Any) -> dict[str, Any]:
    """A comparison's reply, from a worker or in-process: its answer, or its error raised."""
    if kind == "error":
        raise value
    answer: dict[str, Any] = value
    return answer


def plan_in_order(
    mission: Mission,
    robot: RobotConfig,
    max_samples: int | None,
    closed: bool | None,
    progress: Progress | None,
    plant: Plant | None,
) -> tuple[Plan, dict[str, Any] | None]:
    """The plan at ``plant``'s station, after the fastest order when ``closed`` is not None
    (the order is sought on frame points: tube + elevation waypoints are resolved first)."""
    route = None
    if closed is not None:
        if plant is not None:
            frame = resolve_waypoints(mission, robot, plant)
            mission = mission.model_copy(update={"waypoints": frame})
        mission, route = order_fastest(mission, robot, closed, progress)
    return plan_mission(mission, robot, max_samples=max_samples, plant=plant), route


class SupervisedWorker:
    """One worker process and its pipe, (re)started when needed; used by one thread at a time.

    ``target(conn, *args)`` runs in the spawned process and answers with ``serve_requests``.
    ``ask`` sends a request and returns the reply (passing "progress" messages on the way
    to ``progress``); a worker that dies with the request raises
    WorkerStoppedError(``stopped_words``), one that died before taking it is replaced and
    asked again.
    """

    def __init__(
        self, target: Callable[..., None], args: tuple[Any, ...], name: str, stopped_words: str
    ) -> None:
        self._target = target
        self._args = args
        self._name = name
        self._stopped_words = stopped_words
        self.process: BaseProcess | None = None
        self._conn: Connection | None = None

    def ask(self, request: object, progress: Progress | None = None) -> tuple[str, Any]:
        for _ in range(2):
            conn, process = self._running()
            if self._send(conn, request) and self._next(conn, process) == ("taken", None):
                reply = self._next(conn, process)
                while reply is not None and reply[0] == "progress":
                    if progress is not None:
                        progress(float(reply[1]))
                    reply = self._next(conn, process)
                if reply is None:  # it died with the request: this request's failure
                    self.stop(grace_s=0)
                    raise WorkerStoppedError(self._stopped_words)
                return reply
            # It died before it took the request (killed while idle, say): nothing of
            # this request was lost, so its successor answers it without an error.
            self.stop(grace_s=0)
        raise WorkerStoppedError(self._stopped_words)

    @staticmethod
    def _send(conn: Connection, request: object) -> bool:
        try:
            conn.send(request)
        except (OSError, EOFError):
            return False
        return True

    @staticmethod
    def _next(conn: Connection, process: BaseProcess) -> tuple[str, Any] | None:
        """The worker's next message, or None once it has died without one."""
        ready = wait([conn, process.sentinel])
        if conn in ready or conn.poll():  # a message wins over a death right after it
            try:
                message: tuple[str, Any] = conn.recv()
                return message
            except (EOFError, OSError):
                pass
        return None

    def _running(self) -> tuple[Connection, BaseProcess]:
        if self.process is not None and not self.process.is_alive():
            self.stop(grace_s=0)  # died between plans: reaped here, not left a zombie
        if self.process is None or self._conn is None:
            context = multiprocessing.get_context("spawn")
            ours, theirs = context.Pipe()
            process = context.Process(
                target=self._target, args=(theirs, *self._args), name=self._name, daemon=True
            )
            process.start()
            theirs.close()  # only the worker holds that end: its death is our end-of-file
            self.process, self._conn = process, ours
        return self._conn, self.process

    def stop(self, grace_s: float = _STOP_GRACE_S) -> None:
        """Stop the process: asked, then terminated, then killed; always reaped."""
        process, conn, self.process, self._conn = self.process, self._conn, None, None
        if process is None:
            return
        if conn is not None and grace_s > 0:
            with contextlib.suppress(OSError, EOFError):
                conn.send(None)
        process.join(grace_s)
        if process.is_alive():
            process.terminate()
            process.join(_STOP_GRACE_S)
        if process.is_alive():
            process.kill()
            process.join(_STOP_GRACE_S)
        if conn is not None:
            conn.close()


class _Worker(SupervisedWorker):
    """A planning worker of a PlanWorkers pool."""

    def __init__(self, owner: PlanWorkers) -> None:
        super().__init__(_serve, (owner.robot,), "cdpr-plan-worker", _STOPPED)
        self._owner = owner

    def plan(
        self,
        mission: Mission,
        max_samples: int | None,
        closed: bool | None = None,
        progress: Progress | None = None,
        plant: Plant | None = None,
    ) -> tuple[Plan, dict[str, Any] | None]:
        """The plan (and, for ``closed`` not None, the fastest route first), see _serve."""
        path = self._owner.folder() / f"{self._owner.next_job()}.plan"
        try:
            hold_s = self._owner.hold_result_s
            request = (str(path), mission, max_samples, hold_s, closed, plant)
            kind, value = self.ask(request, progress)
            if kind == "error":
                raise value
            if kind == "unsent":
                raise WorkerStoppedError(
                    f"the planning worker could not hand the plan over: {value}; free space "
                    "there or set TMPDIR to a larger folder, then try again"
                )
            try:
                plan = read_plan(path)
            except HandoverError as exc:
                raise WorkerStoppedError(f"{_STOPPED} ({exc})") from exc
            if kind == "infeasible":
                raise PlanningError(list(plan.violations), plan)
            return plan, value
        finally:
            path.unlink(missing_ok=True)  # read, or left by a worker that died writing it

    def compare(self, request: CompareRequest) -> dict[str, Any]:
        """``fastest_to_sharp`` of the request, computed in this worker."""
        return _compared(*self.ask(request))


class PlanWorkers:
    """Plans missions on ``robot`` in ``workers`` processes (0: in the calling thread).

    ``hold_result_s`` is a test hook, read at each plan: the worker waits that long between
    writing the result file and replying, so that a test can kill it at that moment.
    """

    def __init__(self, robot: RobotConfig, workers: int = 1, *, hold_result_s: float = 0.0) -> None:
        self.robot = robot
        self.workers = workers
        self.hold_result_s = hold_result_s
        self._lock = threading.Lock()
        self._all = [_Worker(self) for _ in range(workers)]
        self._idle: queue.LifoQueue[_Worker] = queue.LifoQueue()
        for worker in self._all:
            self._idle.put(worker)
        self._folder: Path | None = None
        self._waiters: ThreadPoolExecutor | None = None
        self._jobs = itertools.count()

    def plan(
        self, mission: Mission, max_samples: int | None = None, plant: Plant | None = None
    ) -> Plan:
        """The plan of ``mission`` (at ``plant``'s station, when given); PlanningError
        (carrying the plan) when it is infeasible, PlanTooLargeError over ``max_samples``,
        WorkerStoppedError if the worker died."""
        return self.plan_ordered(mission, max_samples, plant=plant)[0]

    def plan_ordered(
        self,
        mission: Mission,
        max_samples: int | None = None,
        closed: bool | None = None,
        progress: Progress | None = None,
        plant: Plant | None = None,
    ) -> tuple[Plan, dict[str, Any] | None]:
        """``plan``, after ordering the defects fastest when ``closed`` is not None (an open
        or closed route): the plan of the reordered mission and the route's figures."""
        if self.workers == 0:
            return plan_in_order(mission, self.robot, max_samples, closed, progress, plant)
        worker = self._idle.get()
        try:
            return worker.plan(mission, max_samples, closed, progress, plant)
        finally:
            self._idle.put(worker)

    async def plan_async(
        self, mission: Mission, max_samples: int | None = None, plant: Plant | None = None
    ) -> Plan:
        """``plan`` for the event loop: no request thread waits for the worker.

        The wait happens on one of this pool's own threads (one per worker; later missions
        queue without a thread), not on the few that run request handlers.
        """
        return (await self.plan_ordered_async(mission, max_samples, plant=plant))[0]

    async def plan_ordered_async(
        self,
        mission: Mission,
        max_samples: int | None = None,
        closed: bool | None = None,
        progress: Progress | None = None,
        plant: Plant | None = None,
    ) -> tuple[Plan, dict[str, Any] | None]:
        """``plan_ordered`` for the event loop (see ``plan_async``)."""
        if self.workers == 0:
            return await anyio.to_thread.run_sync(
                lambda: self.plan_ordered(mission, max_samples, closed, progress, plant)
            )
        future = self._waiting().submit(
            self.plan_ordered, mission, max_samples, closed, progress, plant
        )
        return await asyncio.wrap_future(future)

    def compare(self, request: CompareRequest) -> dict[str, Any]:
        """``fastest_to_sharp`` for ``request``, in a worker (0 workers: in this thread):
        a dozen plans, which would hold the console's interpreter for up to 0.2 s."""
        if self.workers == 0:
            return _compared(*_compare(request, self.robot))
        worker = self._idle.get()
        try:
            return worker.compare(request)
        finally:
            self._idle.put(worker)

    async def compare_async(self, request: CompareRequest) -> dict[str, Any]:
        """``compare`` for the event loop, waited on this pool's threads (see plan_async)."""
        if self.workers == 0:
            return await anyio.to_thread.run_sync(lambda: self.compare(request))
        return await asyncio.wrap_future(self._waiting().submit(self.compare, request))

    def close(self) -> None:
        """Stop every worker within a few seconds, busy or not, and remove the result files.

        A plan in progress fails in words (WorkerStoppedError); a later plan starts afresh.
        """
        with self._lock:
            waiters, self._waiters = self._waiters, None
            folder, self._folder = self._folder, None
        idle: list[_Worker] = []
        while True:
            try:
                idle.append(self._idle.get_nowait())
            except queue.Empty:
                break
        for worker in self._all:
            if worker in idle:
                worker.stop()
            elif (busy := worker.process) is not None:  # its waiting thread reaps it
                busy.kill()
        for worker in idle:
            self._idle.put(worker)
        if waiters is not None:
            waiters.shutdown(wait=False, cancel_futures=True)
        if folder is not None:
            shutil.rmtree(folder, ignore_errors=True)

    def folder(self) -> Path:
        """Where workers leave results; made on the first plan (again after close)."""
        with self._lock:
            if self._folder is None or not self._folder.is_dir():
                self._folder = result_folder()
            return self._folder

    def next_job(self) -> str:
        return f"job{next(self._jobs)}"

    def _waiting(self) -> ThreadPoolExecutor:
        with self._lock:
            if self._waiters is None:
                self._waiters = ThreadPoolExecutor(self.workers, thread_name_prefix="plan-wait")
            return self._waiters
