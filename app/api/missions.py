"""The missions folder over REST: list, create, read, replace (If-Match), delete."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Header, Path, Request, Response, status

from app.api.deps import OperatorWho, ServicesDep, Viewer
from app.api.locations import location_of
from app.api.schemas import (
    MISSION_NAME_MAX,
    MISSION_NAME_PATTERN,
    MissionIn,
    MissionList,
    MissionOut,
    Problem,
)
from app.missions.store import MissionEntry, validate_mission_name

router = APIRouter(prefix="/missions", tags=["missions"])
ERRORS: dict[int | str, dict[str, Any]] = {
    code: {"model": Problem} for code in (401, 403, 404, 409, 412, 422, 428)
}
NamePath = Annotated[
    str,
    Path(
        max_length=MISSION_NAME_MAX,
        pattern=MISSION_NAME_PATTERN,
        description="Mission name (its file name)",
    ),
]


def _checked(name: str) -> str:
    return validate_mission_name(name)  # MissionNameError: the one 422 naming the field


def _out(entry: MissionEntry, response: Response) -> MissionOut:
    response.headers["ETag"] = f'"{entry.version}"'
    return MissionOut(
        name=entry.name,
        version=entry.version,
        modified_at=entry.modified_at,
        mission=entry.mission,
        error=entry.error,
        read_only=entry.read_only,
    )


@router.get("", response_model=MissionList, summary="Every mission file", responses=ERRORS)
def list_missions(services: ServicesDep, _: Viewer) -> MissionList:
    entries = services.missions.list()
    return MissionList(
        missions=[
            MissionOut(
                name=e.name,
                version=e.version,
                modified_at=e.modified_at,
                mission=e.mission,
                error=e.error,
                read_only=e.read_only,
            )
            for e in entries
        ]
    )


@router.post(
    "",
    response_model=MissionOut,
    status_code=status.HTTP_201_CREATED,
    summary="Save a new mission (its name is its file name)",
    responses=ERRORS,
)
def create_mission(
    mission: MissionIn,
    services: ServicesDep,
    who: OperatorWho,
    request: Request,
    response: Response,
) -> MissionOut:
    _checked(mission.name)
    entry = services.missions.create(mission)
    services.findings.store.record_action(
        who.name, "mission.create", entry.name, {"version": entry.version}
    )
    response.headers["Location"] = location_of(request, "get_mission", name=entry.name)
    return _out(entry, response)


@router.get("/{name}", response_model=MissionOut, summary="One mission", responses=ERRORS)
def get_mission(name: NamePath, services: ServicesDep, _: Viewer, response: Response) -> MissionOut:
    return _out(services.missions.get(_checked(name)), response)


@router.put(
    "/{name}",
    response_model=MissionOut,
    summary="Replace a mission; If-Match must carry its current version",
    responses=ERRORS,
)
def replace_mission(
    name: NamePath,
    mission: MissionIn,
    services: ServicesDep,
    who: OperatorWho,
    response: Response,
    if_match: Annotated[str | None, Header(description="The version from GET (ETag)")] = None,
) -> MissionOut:
    entry = services.missions.replace(_checked(name), mission, if_match)
    services.findings.store.record_action(
        who.name, "mission.replace", entry.name, {"version": entry.version}
    )
    return _out(entry, response)


@router.delete(
    "/{name}",
    status_code=status.HTTP_204_NO_CONTENT,
    summary="Delete a mission; If-Match must carry its current version",
    responses=ERRORS,
)
def delete_mission(
    name: NamePath,
    services: ServicesDep,
    who: OperatorWho,
    if_match: Annotated[str | None, Header(description="The version from GET (ETag)")] = None,
) -> Response:
    services.missions.delete(_checked(name), if_match)
    services.findings.store.record_action(who.name, "mission.delete", name)
    return Response(status_code=status.HTTP_204_NO_CONTENT)
