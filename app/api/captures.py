"""A run's captures: the camera's pictures at each dwell, their metadata and the PNGs.

The PNG of a capture is content-addressed (its name is the SHA-256 of its bytes), so it
never changes: its ETag is that name (with the thumbnail's width), a client may keep it
for a year, and ``If-None-Match`` answers 304 without reading the file. A picture whose
file was deleted is a 404 problem in words, never a 500; the waypoint is an integer, so
no path parameter reaches the file system (the name comes from the run record and is
checked again before a path is built: app/camera/storage.py).
"""

from __future__ import annotations

import io
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Header, Path, Query, Response
from PIL import Image

from app.api.deps import ServicesDep, Viewer
from app.api.runs import RunIdPath
from app.api.schemas import Problem
from app.api.wire.runs import CaptureList
from app.camera.storage import CaptureCorruptError, CaptureMissingError, encode_png, load_png
from app.errors import InvalidFieldError, NotFoundError
from app.runs.captures import CaptureJobs
from app.services import Services

router = APIRouter(prefix="/runs", tags=["runs"])
ERRORS: dict[int | str, dict[str, Any]] = {c: {"model": Problem} for c in (401, 403, 404, 422)}
MIN_THUMBNAIL_PX = 16
CACHE_CONTROL = "private, max-age=31536000, immutable"  # the bytes under a name never change
WaypointPath = Annotated[
    int, Path(ge=0, le=100_000, description="The waypoint's index in the mission (0 first)")
]


def _cameras(services: Services, run_id: str) -> CaptureJobs:
    services.dispatcher.get_run(run_id)  # 404 in words for an unknown run
    if services.captures is None:
        raise NotFoundError(
            "the camera is off on this console (CDPR_ENABLE_CAMERA=false): no run has pictures"
        )
    return services.captures


@router.get(
    "/{run_id}/captures",
    summary="The run's captures: pose, footprint, exposure, blur, sharpness, image URL",
    response_model=CaptureList,
    response_model_exclude_unset=True,
    responses=ERRORS,
)
def list_captures(run_id: RunIdPath, services: ServicesDep, _: Viewer) -> dict[str, Any]:
    cameras = _cameras(services, run_id)
    return {"run_id": run_id, "captures": cameras.listing(run_id)}


@router.get(
    "/{run_id}/captures/{waypoint}",
    summary="The PNG of a capture (?width= for a thumbnail); ETag, 304 on If-None-Match",
    response_class=Response,
    responses={
        **ERRORS,
        200: {"content": {"image/png": {}}, "description": "The picture, 8-bit grey"},
        304: {"description": "Not modified: the client's copy is this picture"},
    },
)
def capture_image(
    run_id: RunIdPath,
    waypoint: WaypointPath,
    services: ServicesDep,
    _: Viewer,
    width: Annotated[
        int | None,
        Query(
            ge=MIN_THUMBNAIL_PX,
            le=20_000,
            description=f"Thumbnail width, px ({MIN_THUMBNAIL_PX} up to the picture's own "
            "width); none: the picture itself",
        ),
    ] = None,
    if_none_match: Annotated[str | None, Header(max_length=1000)] = None,
) -> Response:
    cameras = _cameras(services, run_id)
    row = cameras.image_name(run_id, waypoint)
    if row is None:
        raise NotFoundError(f"run {run_id} has no capture at waypoint {waypoint}")
    name = row["image"]
    if name is None:
        why = row["reason"] or "it is still being rendered"
        raise NotFoundError(f"the capture at waypoint {waypoint} has no picture: {why}")
    full_width = int(row["data"].get("width_px", 0))
    if width is not None and width > full_width:
        raise InvalidFieldError(
            f"width {width} px is wider than the picture ({full_width} px): ask for "
            f"{MIN_THUMBNAIL_PX}..{full_width}, or no width for the picture itself",
            field="width",
        )
    etag = f'"{name}"' if width is None else f'"{name}-w{width}"'
    headers = {"ETag": etag, "Cache-Control": CACHE_CONTROL}
    if if_none_match is not None and etag in {t.strip() for t in if_none_match.split(",")}:
        return Response(status_code=304, headers=headers)
    try:
        png = load_png(cameras.data_dir, name)
    except CaptureMissingError as exc:
        raise NotFoundError(
            f"the picture of run {run_id} at waypoint {waypoint} is missing: {exc}"
        ) from exc
    except CaptureCorruptError as exc:  # the recorded picture is not there either
        raise NotFoundError(f"the picture of run {run_id} at waypoint {waypoint}: {exc}") from exc
    if width is not None:
        png = _thumbnail(png, width)
    return Response(png, media_type="image/png", headers=headers)


def _thumbnail(png: bytes, width: int) -> bytes:
    with Image.open(io.BytesIO(png)) as img:
        height = max(1, round(img.height * width / img.width))
        small = img.resize((width, height), Image.Resampling.BILINEAR, reducing_gap=2.0)
        return encode_png(np.asarray(small))
