"""Plan a mission and read the plan back, whole or as decimated samples (JSON or CSV)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Header, Path, Query, Request, Response, status
from starlette.concurrency import run_in_threadpool

from app.api.deps import Operator, ServicesDep, Viewer
from app.api.locations import location_of
from app.api.schemas import PlanOut, PlanRequest, Problem, SamplesOut, SegmentOut
from app.api.wire.plans import FastestToSharp
from app.api.wire.system import PlanProgress
from app.errors import InvalidFieldError
from app.missions.store import MissionNameError
from app.plans.service import decimated_samples, samples_csv
from app.plans.settle_choice import fastest_for_async
from cdpr_core import Plan

router = APIRouter(prefix="/plans", tags=["plans"])
ERRORS: dict[int | str, dict[str, Any]] = {c: {"model": Problem} for c in (401, 403, 404, 422)}
PlanIdPath = Annotated[str, Path(max_length=64, description="plan_id from POST /plans")]


def plan_out(plan: Plan, route: dict[str, Any] | None = None) -> PlanOut:
    summary = plan.summary()
    segments = summary.pop("segments")
    return PlanOut(
        plan_id=plan.plan_id,
        mission_name=plan.mission.name,
        duration_s=plan.duration_s,
        n_samples=int(plan.t_s.size),
        control_rate_hz=plan.control_rate_hz,
        summary=summary,
        segments=[SegmentOut(**s) for s in segments],
        warnings=list(plan.warnings),
        order=None if route is None else route["order"],
        time_saved_s=None if route is None else route["time_saved_s"],
        route=route,
    )


@router.post(
    "",
    response_model=PlanOut,
    response_model_exclude_unset=True,  # a route sends only the keys of its method
    status_code=status.HTTP_201_CREATED,
    summary="Plan and check a mission; 422 lists every violation when it is infeasible",
    responses=ERRORS,
)
async def create_plan(
    body: PlanRequest, services: ServicesDep, _: Operator, request: Request, response: Response
) -> PlanOut:
    # Async so that a request waiting for the plan worker holds no request thread: those
    # are few (CDPR_REQUEST_THREADS), and the emergency stop may need one meanwhile.
    mission = body.mission
    if mission is None:
        assert body.mission_name is not None  # the model allows exactly one
        try:
            entry = await run_in_threadpool(services.missions.get, body.mission_name)
        except MissionNameError as exc:  # the same refusal as POST /missions, this field
            raise exc.at("mission_name") from exc
        if entry.mission is None:
            raise InvalidFieldError(
                f"mission '{entry.name}' is not valid: {entry.error}", field="mission_name"
            )
        mission = entry.mission
    plan, route = await services.plans.plan_ordered_async(mission, body.order, body.closed)
    response.headers["Location"] = location_of(request, "get_plan", plan_id=plan.plan_id)
    return await run_in_threadpool(plan_out, plan, route)


@router.get(
    "/progress",
    summary="Fastest orders being sought now, each with the fraction done (0..1)",
    response_model=PlanProgress,
    response_model_exclude_unset=True,
    responses=ERRORS,
)
def plan_progress(services: ServicesDep, _: Viewer) -> dict[str, Any]:
    return {"jobs": services.plans.progress.jobs()}


@router.get(
    "/{plan_id}",
    response_model=PlanOut,
    response_model_exclude_unset=True,
    summary="A plan held by the console",
    responses=ERRORS,
)
def get_plan(plan_id: PlanIdPath, services: ServicesDep, _: Viewer) -> PlanOut:
    return plan_out(services.plans.get(plan_id), services.plans.route_of(plan_id))


@router.get(
    "/{plan_id}/fastest-to-sharp",
    response_model=FastestToSharp,
    response_model_exclude_unset=True,
    summary="Which profile kind and shaping reach this plan's last sharp picture first "
    "(a dozen plans in a worker, kept per plan; missions over 12 waypoints say why not)",
    responses=ERRORS,
)
async def get_fastest_to_sharp(
    plan_id: PlanIdPath, services: ServicesDep, _: Viewer
) -> dict[str, Any]:
    plan = services.plans.get(plan_id)
    return await fastest_for_async(plan, services.plans.workers)


@router.get(
    "/{plan_id}/samples",
    response_model=SamplesOut,
    summary="Decimated samples as JSON columns, or CSV with 'Accept: text/csv'",
    responses={**ERRORS, 200: {"content": {"text/csv": {}}}},
)
def get_samples(
    plan_id: PlanIdPath,
    services: ServicesDep,
    _: Viewer,
    rate_hz: Annotated[
        float,
        Query(gt=0, le=10_000, allow_inf_nan=False, description="Samples per second wanted, Hz"),
    ] = 50.0,
    accept: Annotated[str | None, Header()] = None,
) -> Any:
    samples = decimated_samples(services.plans.get(plan_id), rate_hz)
    if accept and "text/csv" in accept:
        return Response(samples_csv(samples), media_type="text/csv")
    return samples
