"""Findings: one per captured defect of a run, its audit, the history by place, exports."""

from __future__ import annotations

import re
from datetime import date, timedelta
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Header, Path, Query, Response
from pydantic import BeforeValidator

from app.api.deps import OperatorWho, ServicesDep, Viewer
from app.api.schemas import Problem
from app.api.wire.system import ActionPage
from app.findings.exports import findings_csv, pdf_file_name, report_csv, report_pdf
from app.findings.schemas import FindingHistory, FindingIn, FindingOut, FindingPage
from app.findings.store import PAGE_MAX, FindingFilter
from app.findings.vocabulary import WORK_ORDER_MAX, Kind, Severity

router = APIRouter(tags=["findings"])
ERRORS: dict[int | str, dict[str, Any]] = {
    code: {"model": Problem} for code in (401, 403, 404, 409, 412, 422, 428)
}
RunIdPath = Annotated[str, Path(max_length=64, description="run_id from POST /runs")]
WaypointPath = Annotated[
    int, Path(ge=0, le=1_000_000, description="The waypoint's index, as in the report")
]
EXPORT_ROWS_MAX = 100_000
_DAY = re.compile(r"\d{4}-\d{2}-\d{2}")


def _iso_day(value: Any) -> Any:
    """Only a calendar day, YYYY-MM-DD (pydantic alone also takes '0' as a Unix time)."""
    if isinstance(value, str) and not _DAY.fullmatch(value):
        raise ValueError("must be a day as YYYY-MM-DD (UTC)")
    return value


Day = Annotated[date, BeforeValidator(_iso_day)]


def _with_etag(finding: dict[str, Any], response: Response) -> FindingOut:
    response.headers["ETag"] = f'"{finding["etag"]}"'
    return FindingOut.model_validate(finding)


@router.put(
    "/runs/{run_id}/defects/{waypoint}/finding",
    response_model=FindingOut,
    summary="Record what was seen at a captured defect (If-Match to change it)",
    responses={**ERRORS, 201: {"model": FindingOut, "description": "The first finding"}},
)
def put_finding(
    run_id: RunIdPath,
    waypoint: WaypointPath,
    body: FindingIn,
    services: ServicesDep,
    who: OperatorWho,
    response: Response,
    if_match: Annotated[
        str | None, Header(max_length=100, description="The finding's ETag (later writes)")
    ] = None,
    if_none_match: Annotated[
        str | None,
        Header(max_length=200, description="'*': only if there is none yet (or ETags)"),
    ] = None,
) -> FindingOut:
    finding, created = services.findings.put(
        run_id,
        waypoint,
        body.model_dump(),
        who.name,
        if_match=if_match,
        if_none_match=if_none_match,
    )
    if created:
        response.status_code = 201
    return _with_etag(finding, response)


@router.get(
    "/runs/{run_id}/defects/{waypoint}/finding",
    response_model=FindingOut,
    summary="The finding of one defect",
    responses=ERRORS,
)
def get_finding(
    run_id: RunIdPath, waypoint: WaypointPath, services: ServicesDep, _: Viewer, response: Response
) -> FindingOut:
    return _with_etag(services.findings.get(run_id, waypoint), response)


@router.get(
    "/runs/{run_id}/defects/{waypoint}/finding/history",
    response_model=FindingHistory,
    summary="Every change of the finding: who, when, old and new",
    responses=ERRORS,
)
def finding_history(
    run_id: RunIdPath, waypoint: WaypointPath, services: ServicesDep, _: Viewer
) -> FindingHistory:
    changes = services.findings.history(run_id, waypoint)
    return FindingHistory.model_validate(
        {"run_id": run_id, "waypoint": waypoint, "changes": changes}
    )


def finding_filter(
    wall: Annotated[str | None, Query(max_length=50, description="Wall name")] = None,
    tube_min: Annotated[int | None, Query(ge=0, le=1_000_000, description="Lowest tube")] = None,
    tube_max: Annotated[int | None, Query(ge=0, le=1_000_000, description="Highest tube")] = None,
    elevation_min_mm: Annotated[
        float | None, Query(ge=-1e6, le=1e6, description="Lowest elevation, mm")
    ] = None,
    elevation_max_mm: Annotated[
        float | None, Query(ge=-1e6, le=1e6, description="Highest elevation, mm")
    ] = None,
    kind: Annotated[list[Kind] | None, Query(description="Any of these kinds")] = None,
    severity: Annotated[list[Severity] | None, Query(description="Any of these")] = None,
    since: Annotated[Day | None, Query(description="Inspected on or after this day (UTC)")] = None,
    until: Annotated[Day | None, Query(description="Inspected on or before this day")] = None,
    work_order: Annotated[
        str | None, Query(min_length=1, max_length=WORK_ORDER_MAX, description="Work order")
    ] = None,
    run_id: Annotated[str | None, Query(max_length=64, description="One run's")] = None,
    latest_per_place: Annotated[
        bool, Query(description="Only the newest finding at each place (the wall map)")
    ] = False,
) -> FindingFilter:
    where = FindingFilter(
        wall=wall,
        tube_min=tube_min,
        tube_max=tube_max,
        elevation_min_mm=elevation_min_mm,
        elevation_max_mm=elevation_max_mm,
        kinds=tuple(kind or ()),
        severities=tuple(severity or ()),
        since=since.isoformat() if since else None,
        until=(until + timedelta(days=1)).isoformat() if until else None,
        work_order=work_order,
        run_id=run_id,
        latest_per_place=latest_per_place,
    )
    if since and until and since > until:  # the stored bound is the next day: say the days
        FindingFilter(since=since.isoformat(), until=until.isoformat()).check()
    where.check()
    return where


Filter = Annotated[FindingFilter, Depends(finding_filter)]


@router.get(
    "/findings",
    response_model=FindingPage,
    summary="Findings by place, kind, severity, date and work order, newest first",
    responses=ERRORS,
)
def list_findings(
    services: ServicesDep,
    _: Viewer,
    where: Filter,
    limit: Annotated[int, Query(ge=1, le=PAGE_MAX, description="Page size")] = 50,
    offset: Annotated[int, Query(ge=0, le=1_000_000, description="Findings to skip")] = 0,
) -> FindingPage:
    found, more = services.findings.store.search(where, limit, offset)
    return FindingPage(
        findings=[FindingOut.model_validate(f) for f in found],
        limit=limit,
        offset=offset,
        next_offset=offset + limit if more else None,
    )


@router.get(
    "/findings.csv",
    summary="The findings a filter selects, as CSV (UTF-8)",
    response_class=Response,
    responses=ERRORS,
)
def list_findings_csv(services: ServicesDep, _: Viewer, where: Filter) -> Response:
    found, _more = services.findings.store.search(where, EXPORT_ROWS_MAX, 0)
    body, name = findings_csv(found, where)
    return _file(body, "text/csv; charset=utf-8", name)


@router.get(
    "/runs/{run_id}/report.csv",
    summary="The run's report as CSV, one row per defect",
    response_class=Response,
    responses=ERRORS,
)
def run_report_csv(run_id: RunIdPath, services: ServicesDep, _: Viewer) -> Response:
    body, name = report_csv(services.findings.report(run_id))
    return _file(body, "text/csv; charset=utf-8", name)


@router.get(
    "/runs/{run_id}/report.pdf",
    summary="The run's report as a self-contained PDF",
    response_class=Response,
    responses=ERRORS,
)
def run_report_pdf(run_id: RunIdPath, services: ServicesDep, _: Viewer) -> Response:
    report = services.findings.report(run_id)
    return _file(
        report_pdf(report, services.settings.data_dir), "application/pdf", pdf_file_name(report)
    )


@router.get("/actions", summary="Who did what: every recorded write, newest first",
            response_model=ActionPage, response_model_exclude_unset=True,
            responses=ERRORS)  # fmt: skip
def list_actions(
    services: ServicesDep,
    _: Viewer,
    limit: Annotated[int, Query(ge=1, le=PAGE_MAX, description="Page size")] = 100,
    offset: Annotated[int, Query(ge=0, le=1_000_000, description="Actions to skip")] = 0,
) -> dict[str, Any]:
    actions = services.findings.store.actions(limit, offset)
    return {"actions": actions, "limit": limit, "offset": offset}


def _file(body: bytes, media_type: str, name: str) -> Response:
    return Response(
        body,
        media_type=media_type,
        headers={"Content-Disposition": f'attachment; filename="{name}"'},
    )
