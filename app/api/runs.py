"""Runs: dispatch a previewed plan, follow it, pause, resume, abort, read its record."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Header, Path, Query, Request, Response, status

from app.api.deps import OperatorWho, ServicesDep, Viewer
from app.api.locations import location_of
from app.api.schemas import (
    IDEMPOTENCY_KEY_PATTERN,
    Problem,
    RunContinue,
    RunCreate,
    RunList,
    RunOut,
)
from app.api.wire.runs import RunEvents, RunReport, TelemetryPage
from app.idempotency import IdempotencyStore
from app.runs.continuation import continue_run
from app.runs.models import RunInfo
from app.runs.store import TELEMETRY_PAGE_DEFAULT, TELEMETRY_PAGE_MAX
from app.services import Services

router = APIRouter(prefix="/runs", tags=["runs"])
ERRORS: dict[int | str, dict[str, Any]] = {
    code: {"model": Problem} for code in (401, 403, 404, 409, 422)
}
RunIdPath = Annotated[str, Path(max_length=64, description="run_id from POST /runs")]


def _out(run: RunInfo, links: dict[str, Any] | None = None) -> RunOut:
    extra = {} if links is None else {k: links[k] for k in ("continues", "continued_by")}
    return RunOut.model_validate({**run.to_dict(), **extra})


def _linked(services: Services, runs: list[RunInfo]) -> list[RunOut]:
    """Runs with their continuation links (issue 15), read in one query."""
    links = services.runs.continuation_links([r.run_id for r in runs])
    return [_out(r, links[r.run_id]) for r in runs]


def _linked_one(services: Services, run: RunInfo) -> RunOut:
    """One run with its links: every answer about a run carries them alike."""
    return _linked(services, [run])[0]


IdempotencyKey = Annotated[
    str | None,
    Header(
        description="Any unique string of visible ASCII (inner spaces allowed); retries reuse it",
        max_length=200,
        pattern=IDEMPOTENCY_KEY_PATTERN,
    ),
]


@router.post(
    "",
    response_model=RunOut,
    status_code=status.HTTP_202_ACCEPTED,
    summary="Dispatch a plan; a retry with the same Idempotency-Key returns the same run",
    responses=ERRORS,
)
def create_run(
    body: RunCreate,
    services: ServicesDep,
    who: OperatorWho,
    request: Request,
    response: Response,
    idempotency_key: Annotated[
        str | None,
        Header(
            description="Any unique string of visible ASCII (inner spaces allowed); "
            "retries reuse it",
            max_length=200,
            pattern=IDEMPOTENCY_KEY_PATTERN,
        ),
    ] = None,
) -> RunOut:
    store: IdempotencyStore = services.idempotency
    fingerprint = f"{body.plan_id}|{body.move_to_start}" + (
        f"|{body.work_order}" if body.work_order is not None else ""
    )
    with store.lock:
        if idempotency_key is not None:
            key = store.check_key(idempotency_key)
            existing = store.find(key, fingerprint)
            if existing is not None:
                response.headers["Location"] = location_of(request, "get_run", run_id=existing)
                response.headers["Idempotent-Replayed"] = "true"  # the run of the first try
                return _linked_one(services, services.dispatcher.get_run(existing))
        plan = services.plans.get(body.plan_id)
        run = services.dispatcher.dispatch(plan, move_to_start=body.move_to_start)
        work_order = body.work_order or plan.mission.work_order
        services.findings.store.record_run(run.run_id, who.name, work_order)
        services.findings.store.record_action(
            who.name,
            "run.dispatch",
            run.run_id,
            {"plan_id": plan.plan_id, "work_order": work_order},
        )
        if idempotency_key is not None:
            store.save(idempotency_key, fingerprint, run.run_id)
    response.headers["Location"] = location_of(request, "get_run", run_id=run.run_id)
    return _linked_one(services, run)


@router.get("", response_model=RunList, summary="Runs, newest first", responses=ERRORS)
def list_runs(
    services: ServicesDep,
    _: Viewer,
    limit: Annotated[int, Query(ge=1, le=200, description="Page size")] = 20,
    offset: Annotated[int, Query(ge=0, le=1_000_000, description="Runs to skip")] = 0,
) -> RunList:
    runs = services.dispatcher.list_runs(limit, offset)
    return RunList(runs=_linked(services, runs), limit=limit, offset=offset)


@router.get("/{run_id}", response_model=RunOut, summary="One run", responses=ERRORS)
def get_run(run_id: RunIdPath, services: ServicesDep, _: Viewer) -> RunOut:
    return _linked_one(services, services.dispatcher.get_run(run_id))


@router.post(
    "/{run_id}/continue",
    response_model=RunOut,
    status_code=status.HTTP_202_ACCEPTED,
    summary="A new run from the platform's position over the defects a faulted, aborted or "
    "interrupted run did not capture; a retry with the same Idempotency-Key returns it",
    responses=ERRORS,
)
def continue_stopped_run(
    run_id: RunIdPath,
    services: ServicesDep,
    who: OperatorWho,
    request: Request,
    response: Response,
    idempotency_key: IdempotencyKey = None,
    body: RunContinue | None = None,
) -> RunOut:
    asked = body or RunContinue()
    store: IdempotencyStore = services.idempotency
    fingerprint = f"continue|{run_id}|{asked.use_run_copy}"
    with store.lock:  # also keeps two continuations of one run from racing
        if idempotency_key is not None:
            key = store.check_key(idempotency_key)
            existing = store.find(key, fingerprint)
            if existing is not None:
                response.headers["Location"] = location_of(request, "get_run", run_id=existing)
                response.headers["Idempotent-Replayed"] = "true"
                return _linked_one(services, services.dispatcher.get_run(existing))
        run = continue_run(
            run_id,
            dispatcher=services.dispatcher,
            plans=services.plans,
            missions=services.missions,
            use_run_copy=asked.use_run_copy,
        )
        findings = services.findings.store  # who continued it; the work order carries over
        findings.record_run(
            run.run_id, who.name, (findings.run_meta(run_id) or {}).get("work_order")
        )
        findings.record_action(who.name, "run.continue", run.run_id, {"continues": run_id})
        if idempotency_key is not None:
            store.save(idempotency_key, fingerprint, run.run_id)
    response.headers["Location"] = location_of(request, "get_run", run_id=run.run_id)
    return _linked_one(services, run)


@router.post("/{run_id}/pause", response_model=RunOut, summary="Decelerate along the path and hold",
             responses=ERRORS)  # fmt: skip
def pause_run(run_id: RunIdPath, services: ServicesDep, who: OperatorWho) -> RunOut:
    run = services.dispatcher.pause(run_id)
    services.findings.store.record_action(who.name, "run.pause", run_id)
    return _linked_one(services, run)


@router.post("/{run_id}/resume", response_model=RunOut, summary="Continue a paused run",
             responses=ERRORS)  # fmt: skip
def resume_run(run_id: RunIdPath, services: ServicesDep, who: OperatorWho) -> RunOut:
    run = services.dispatcher.resume(run_id)
    services.findings.store.record_action(who.name, "run.resume", run_id)
    return _linked_one(services, run)


@router.post("/{run_id}/abort", response_model=RunOut,
             summary="Stop along the path at the maximum deceleration and disable the drive",
             responses=ERRORS)  # fmt: skip
def abort_run(run_id: RunIdPath, services: ServicesDep, who: OperatorWho) -> RunOut:
    run = services.dispatcher.abort(run_id)
    services.findings.store.record_action(who.name, "run.abort", run_id)
    return _linked_one(services, run)


@router.get("/{run_id}/events", summary="State changes, faults and captures, in order",
            response_model=RunEvents, response_model_exclude_unset=True,
            responses=ERRORS)  # fmt: skip
def run_events(run_id: RunIdPath, services: ServicesDep, _: Viewer) -> dict[str, Any]:
    return {"run_id": run_id, "events": services.dispatcher.events(run_id)}


@router.get("/{run_id}/report",
            summary="Inspection report: per defect the target, reached position, error, time",
            response_model=RunReport, response_model_exclude_unset=True,
            responses=ERRORS)  # fmt: skip
def run_report(run_id: RunIdPath, services: ServicesDep, _: Viewer) -> dict[str, Any]:
    # With the wall place, the finding, who ran it and the work order (app/findings).
    report: dict[str, Any] = services.findings.report(run_id)
    return report


@router.get("/{run_id}/telemetry",
            summary="Measured samples of the run (about 50 Hz; decimated once old), by pages",
            response_model=TelemetryPage, response_model_exclude_unset=True,
            responses=ERRORS)  # fmt: skip
def run_telemetry(
    run_id: RunIdPath,
    services: ServicesDep,
    _: Viewer,
    limit: Annotated[
        int,
        Query(
            ge=1,
            le=TELEMETRY_PAGE_MAX,
            description=f"Rows in this page, at most {TELEMETRY_PAGE_MAX:,} (a 10-minute run "
            "at 50 Hz has 30,000)",
        ),
    ] = TELEMETRY_PAGE_DEFAULT,
    cursor: Annotated[
        str | None,
        Query(max_length=64, description="next_cursor of the previous page; none: the first"),
    ] = None,
) -> dict[str, Any]:
    rows, next_cursor = services.runs.telemetry_page(run_id, limit, cursor)
    decimation = services.runs.decimated(run_id)
    return {
        "run_id": run_id,
        "samples": rows,
        "next_cursor": next_cursor,  # None: this was the last page
        "decimated_hz": None if decimation is None else decimation.rate_hz,
    }
