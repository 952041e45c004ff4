"""Continue a stopped run: a new run from where the platform is over the defects left.

A faulted, aborted or interrupted run can be continued once: the new run starts at the
platform's current position and visits the defects the old one did not capture, in the
same order, with the run's own profile; it is planned and checked like any plan and
dispatched like any run. The two are linked in the run store (``run_continuations``), so
the links, and which run captured each defect (``captured_in_run`` on the old run's
report), survive a console restart.

Which defects are left is decided by ``left_to_capture`` alone (one rule, one place):
the camera's blur check, when it lands, adds its condition there.

The continuation visits the defects only: waypoints without a dwell (no capture) are
not kept, the move from the current position to the first defect left is the first
segment. When the mission's file changed since the run was dispatched, the
continuation is refused naming the file's version, unless ``use_run_copy`` asks for
the run's own copy of the mission (kept in the run record).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from app.errors import ConflictError, NotFoundError
from app.runs.models import ACTIVE_STATES, RunInfo, RunState
from app.runs.report import build_report
from app.runs.store import RunStore
from cdpr_core import Mission

CONTINUABLE = frozenset({RunState.FAULTED, RunState.ABORTED, RunState.INTERRUPTED})
START_LABEL = "continue from here"
ReportOf = Callable[[str], dict[str, Any]]


def left_to_capture(defect: dict[str, Any]) -> bool:
    """A defect of a report that a continuation visits again: not captured with a position,
    or its picture is flagged blurred (a picture still rendering is not judged yet)."""
    picture = defect.get("capture")
    blurred = picture is not None and picture.get("sharp") is False
    return bool(defect["status"] != "captured" or blurred)


def annotate_report(
    report: dict[str, Any], run_id: str, store: RunStore, report_of: ReportOf
) -> dict[str, Any]:
    """``report`` with ``captured_in_run`` on each defect (this run, a run continuing it,
    or None), the links, and ``continuation``: whether it can be continued, and how many
    of its defects are left."""
    defects = report["defects"]
    links = store.continuation_links([run_id])[run_id]
    captured_in: list[str | None] = [None if left_to_capture(d) else run_id for d in defects]
    # Follow the chain of continuations: defect k of run B came from waypoint
    # defect_sources[k] of the run B continues.
    pending = {d["waypoint"]: i for i, d in enumerate(defects) if captured_in[i] is None}
    seen, following = {run_id}, links["continued_by"]
    while following is not None and pending and following not in seen:
        seen.add(following)
        step = store.continuation_links([following])[following]
        later = report_of(following)["defects"]
        still: dict[int, int] = {}
        for source, defect in zip(step["defect_sources"] or [], later, strict=False):
            if source not in pending:
                continue
            if left_to_capture(defect):
                still[defect["waypoint"]] = pending[source]
            else:
                captured_in[pending[source]] = following
        pending, following = still, step["continued_by"]
    for defect, where in zip(defects, captured_in, strict=True):
        defect["captured_in_run"] = where
    n_left = sum(left_to_capture(d) for d in defects)
    state = RunState(report["run"]["state"])
    report["continues"] = links["continues"]
    report["continued_by"] = links["continued_by"]
    report["continuation"] = {
        "n_left": n_left,
        "n_defects": len(defects),
        "possible": refusal(state, report["run"]["stopping"], links, n_left, run_id) is None,
        "why_not": refusal(state, report["run"]["stopping"], links, n_left, run_id),
    }
    return report


def continuation_offer(dispatcher: Any, run_id: str) -> dict[str, Any]:
    """The report's ``continuation`` for ``run_id``, built without the run's telemetry
    (the scene asks for it every few seconds; a long run has tens of thousands of rows)."""
    store: RunStore = dispatcher.store

    def own(rid: str) -> dict[str, Any]:
        return build_report(dispatcher.get_run(rid), store.run_record(rid), store.events(rid), [])

    offer: dict[str, Any] = annotate_report(own(run_id), run_id, store, own)["continuation"]
    return offer


def refusal(
    state: RunState, stopping: bool, links: dict[str, Any], n_left: int, run_id: str
) -> str | None:
    """Why this run cannot be continued, in words; None when it can (another active run
    and a changed mission file are checked when continuing)."""
    if state is RunState.COMPLETED:
        return (
            f"run {run_id} completed: it visited every defect, so there is nothing to "
            "continue (plan the mission again to inspect it again)"
        )
    if state in ACTIVE_STATES or stopping:
        return (
            f"run {run_id} is still {state}{' and coming to rest' if stopping else ''}: "
            "only a faulted, aborted or interrupted run is continued (a paused one resumes)"
        )
    if links["continued_by"] is not None:
        return (
            f"run {run_id} was continued already by run {links['continued_by']}: continue "
            "that one if it stopped too"
        )
    if n_left == 0:
        return f"nothing left to capture: every defect of run {run_id} was captured"
    return None


def _same_defects(a: Mission, b: Mission) -> bool:
    """The same mission up to the order of the waypoints after the first (a plan in the
    fastest order runs the file's waypoints reordered; a closed one returns to the start,
    which adds the start once more at the end)."""
    if a.model_dump(exclude={"waypoints"}) != b.model_dump(exclude={"waypoints"}):
        return False
    wa, wb = _open_route(a), _open_route(b)
    if wa[:1] != wb[:1]:
        return False

    def key(w: dict[str, Any]) -> str:
        return repr(sorted(w.items()))

    return sorted(map(key, wa[1:])) == sorted(map(key, wb[1:]))


def _open_route(mission: Mission) -> list[dict[str, Any]]:
    """The mission's waypoints without a closing return to the start."""
    points = [w.model_dump() for w in mission.waypoints]
    if len(points) > 1 and points[-1] == points[0]:
        return points[:-1]
    return points


def _root(store: RunStore, run_id: str) -> str:
    """The first run of a chain of continuations: the one dispatched from the file."""
    seen = {run_id}
    while (before := store.continuation_links([run_id])[run_id]["continues"]) is not None:
        if before in seen:
            break
        seen.add(before)
        run_id = before
    return run_id


def check_mission_file(missions: Any, store: RunStore, run_id: str, use_run_copy: bool) -> None:
    """Refuse (409, naming the file's version) when the mission file the run came from
    changed since, unless ``use_run_copy``. A run of a mission never stored (an inline
    mission, a scene draft) has no file to change: its own copy is used."""
    if use_run_copy:
        return
    root = _root(store, run_id)
    dispatched = Mission.model_validate(store.run_record(root)["mission"])
    try:
        entry = missions.get(dispatched.name)
    except NotFoundError:
        return
    if entry.mission is not None and _same_defects(entry.mission, dispatched):
        return
    raise ConflictError(
        f"the mission file '{entry.name}' changed since run {root} was dispatched from it "
        f"(it is version {entry.version} now): send use_run_copy true to continue with the "
        "run's own copy of the mission, or plan the file again",
        mission_version=entry.version,
    )


def continuation_mission(
    record: dict[str, Any], report: dict[str, Any], here_mm: tuple[float, float]
) -> tuple[Mission, list[int]]:
    """The mission of the continuation: from ``here_mm`` over the defects left, in order,
    with the run's own profile; and for each of its defects the old run's waypoint."""
    dispatched = Mission.model_validate(record["mission"])
    left = [d for d in report["defects"] if left_to_capture(d)]
    start = {"x_mm": float(here_mm[0]), "y_mm": float(here_mm[1]), "label": START_LABEL}
    waypoints = [start] + [
        {
            "x_mm": float(d["target_mm"][0]),
            "y_mm": float(d["target_mm"][1]),
            "dwell_s": float(d["dwell_s"]),
            "label": d["label"],
        }
        for d in left
    ]
    body = dispatched.model_dump(exclude={"waypoints"})
    mission = Mission.model_validate({**body, "waypoints": waypoints})
    return mission, [int(d["waypoint"]) for d in left]


def continue_run(
    run_id: str,
    *,
    dispatcher: Any,
    plans: Any,
    missions: Any,
    use_run_copy: bool = False,
) -> RunInfo:
    """Dispatch the continuation of ``run_id`` and link the two (see the module docstring).
    ConflictError in words for every refusal; PlanningError (422) if the plan is not
    feasible; nothing is stored unless the new run is dispatched."""
    store: RunStore = dispatcher.store
    report = dispatcher.report(run_id)  # 404 for an unknown run
    info = report["run"]
    why = refusal(
        RunState(info["state"]),
        info["stopping"],
        store.continuation_links([run_id])[run_id],
        report["continuation"]["n_left"],
        run_id,
    )
    if why is not None:
        raise ConflictError(why, run_id=run_id)
    active = dispatcher.current_run()
    if active is not None:
        raise ConflictError(
            f"run {active.run_id} is {active.state}: one run at a time; continue run "
            f"{run_id} once it has ended",
            run_id=active.run_id,
        )
    check_mission_file(missions, store, run_id, use_run_copy)
    here = dispatcher.drive.telemetry().reference_position_mm
    if here is None:
        raise ConflictError("the drive cannot tell where the platform is: home it")
    mission, sources = continuation_mission(store.run_record(run_id), report, here)
    plan = plans.plan(mission)
    run: RunInfo = dispatcher.dispatch(plan, move_to_start=True, continues=(run_id, sources))
    return run
