"""The plant over REST: its walls and the frame's station (moved with If-Match), and
stations proposed for a list of defects."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Header, Response
from pydantic import BaseModel, ConfigDict, Field

from app.api.deps import Operator, OperatorWho, ServicesDep, Viewer
from app.api.schemas import Problem
from app.plant.proposal import propose
from app.plant.service import station_version
from cdpr_core import Plant, Station, Wall
from cdpr_core.stations import MAX_DEFECTS

router = APIRouter(prefix="/plant", tags=["plant"])
ERRORS: dict[int | str, dict[str, Any]] = {
    code: {"model": Problem} for code in (401, 403, 409, 412, 422, 428)
}


class PlantOut(BaseModel):
    """The plant's walls and where the frame stands now (its version is also the ETag)."""

    plant: str = Field(description="Plant name")
    walls: list[Wall] = Field(description="The tube walls, as the plant file gives them")
    station: Station = Field(description="Where the frame stands now")
    version: str = Field(description="Version of the station; send it in If-Match to move it")
    notes: str = Field(description="The plant file's notes: assumptions, provenance")


class DefectIn(BaseModel):
    """A defect the plant's way: wall (default: the station's), tube, elevation."""

    model_config = ConfigDict(
        strict=True,
        extra="forbid",
        allow_inf_nan=False,
        json_schema_extra={"examples": [{"wall": "rear", "tube": 87, "elevation_mm": 32514}]},
    )

    wall: str | None = Field(None, min_length=1, max_length=50, description="Wall name")
    tube: int = Field(ge=0, le=1_000_000, description="Tube number, the plant's numbering")
    elevation_mm: float = Field(ge=-1e6, le=1e6, description="Elevation, plant datum, mm")
    across_mm: float = Field(0.0, ge=-1e6, le=1e6, description="Offset from the tube axis, mm")


class StationsRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    defects: list[DefectIn] = Field(
        min_length=1, max_length=MAX_DEFECTS, description=f"At most {MAX_DEFECTS} defects"
    )


class ProposedStation(BaseModel):
    wall: str
    frame_origin_u_mm: float
    frame_origin_elevation_mm: float
    defects: list[int] = Field(description="Indices (into the request's defects) it reaches")
    x_mm: list[float] = Field(description="Those defects' frame x at this station, mm")
    y_mm: list[float] = Field(description="Those defects' frame y at this station, mm")
    current: bool = Field(description="True when it is where the frame stands now")


class StationsOut(BaseModel):
    stations: list[ProposedStation] = Field(description="Greedy cover, wall by wall")
    count: int = Field(description="Number of stations proposed")
    lower_bound: int = Field(description="No cover of the reachable defects needs fewer")
    unreached: list[int] = Field(
        description="Defects no station that keeps the frame on its wall reaches"
    )
    n_defects: int


def _out(plant: Plant, response: Response) -> PlantOut:
    version = station_version(plant.station)
    response.headers["ETag"] = f'"{version}"'
    return PlantOut(
        plant=plant.plant,
        walls=plant.walls,
        station=plant.station,
        version=version,
        notes=plant.notes,
    )


@router.get("", response_model=PlantOut, summary="Walls and the frame's station", responses=ERRORS)
def get_plant(services: ServicesDep, _: Viewer, response: Response) -> PlantOut:
    return _out(services.plant.plant, response)


@router.put(
    "/station",
    response_model=PlantOut,
    summary="Record a move of the frame; If-Match must carry the station's version",
    responses=ERRORS,
)
def move_station(
    station: Station,
    services: ServicesDep,
    who: OperatorWho,
    response: Response,
    if_match: Annotated[
        str | None, Header(description="The version from GET /plant (ETag)")
    ] = None,
) -> PlantOut:
    moved = services.plant.move(station, if_match, services.dispatcher.while_no_run)
    services.findings.store.record_action(
        who.name, "station.move", moved.station.wall, moved.station.model_dump(mode="json")
    )
    return _out(moved, response)


@router.post(
    "/stations",
    response_model=StationsOut,
    summary="Propose few frame stations that reach every defect (wall, tube, elevation)",
    responses=ERRORS,
)
def propose_for_defects(body: StationsRequest, services: ServicesDep, _: Operator) -> Any:
    return propose(services.plant.plant, services.robot, [d.model_dump() for d in body.defects])
