"""The inspection camera: sensor, lens, standoff and exposure, and its footprint on the wall.

Pinhole camera looking straight at the wall (``../shared/spec/INSPECTION.md``): the
optical axis is the wall normal through the platform; the tube crowns are
``standoff_mm`` from the lens. On the crown plane the image covers

    footprint_width_mm  = 2 * standoff_mm * tan(hfov_deg / 2)
    footprint_height_mm = footprint_width_mm * height_px / width_px
    mm_per_px           = footprint_width_mm / width_px

and a wall point (x_w, y_w) seen from the platform at (x, y) lands at
``col = width_px / 2 + (x_w - x) / mm_per_px``, ``row = height_px / 2 - (y_w - y) /
mm_per_px`` (rows grow downwards, integer values are pixel centres).

The defaults are a Basler dart daA1280-54um (onsemi AR0134 global-shutter CMOS,
1280 x 960 px of 3.75 um, a 4.8 x 3.6 mm sensor) behind a Computar M0814-MP2 8 mm
lens: hfov = 2 atan(4.8 / (2 * 8)) = 33.40 deg (``missions/robot.json`` notes).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pydantic import BaseModel, ConfigDict, Field

from cdpr_core._models import STRICT
from cdpr_core.errors import FieldProblem

if TYPE_CHECKING:
    from cdpr_core.mission import Mission
    from cdpr_core.robot import RobotConfig


# 2 atan(sensor width / (2 f)) for the 4.8 mm wide AR0134 behind an 8 mm lens, deg.
DEFAULT_HFOV_DEG = round(math.degrees(2 * math.atan(4.8 / (2 * 8.0))), 2)


class CameraSpec(BaseModel):
    """The camera on the platform (the robot file's ``camera`` block)."""

    model_config = ConfigDict(
        **STRICT,
        json_schema_extra={
            "examples": [
                {
                    "width_px": 1280,
                    "height_px": 960,
                    "hfov_deg": DEFAULT_HFOV_DEG,
                    "standoff_mm": 300.0,
                    "exposure_ms": 5.0,
                    "read_noise": 1.5,
                    "max_blur_px": 1.0,
                }
            ]
        },
    )

    width_px: int = Field(1280, gt=0, le=20_000, description="Image width, pixels")
    height_px: int = Field(960, gt=0, le=20_000, description="Image height, pixels")
    hfov_deg: float = Field(
        DEFAULT_HFOV_DEG,
        gt=0,
        lt=170,
        description="Horizontal field of view of sensor and lens, degrees",
    )
    standoff_mm: float = Field(
        300.0, gt=0, le=10_000, description="Distance from the lens to the tube crowns, mm"
    )
    exposure_ms: float = Field(5.0, gt=0, le=10_000, description="Exposure time, ms")
    read_noise: float = Field(
        1.5,
        ge=0,
        le=100,
        description="Sensor noise, standard deviation in 8-bit grey levels (DN)",
    )
    max_blur_px: float = Field(
        1.0, gt=0, le=1000, description="Longest motion blur of a capture still called sharp, px"
    )

    @property
    def footprint_width_mm(self) -> float:
        """Width of the image on the crown plane: 2 standoff tan(hfov / 2), mm."""
        return 2.0 * self.standoff_mm * math.tan(math.radians(self.hfov_deg) / 2.0)

    @property
    def footprint_height_mm(self) -> float:
        """Height of the image on the crown plane (square pixels), mm."""
        return self.footprint_width_mm * self.height_px / self.width_px

    @property
    def mm_per_px(self) -> float:
        """Scale on the crown plane, mm per pixel."""
        return self.footprint_width_mm / self.width_px

    @property
    def exposure_s(self) -> float:
        return self.exposure_ms / 1000.0

    def blur_px(self, speed_mm_s: float) -> float:
        """Blur length of an exposure taken at a constant speed parallel to the wall, px."""
        return speed_mm_s * self.exposure_s / self.mm_per_px


def footprint_problem(camera: CameraSpec, frame_width_mm: float, frame_height_mm: float) -> str:
    """Why the camera's footprint cannot fit in the frame, or '' when it fits."""
    w, h = camera.footprint_width_mm, camera.footprint_height_mm
    if w <= frame_width_mm and h <= frame_height_mm:
        return ""
    return (
        f"the image footprint {w:.0f} x {h:.0f} mm (standoff_mm {camera.standoff_mm:g}, "
        f"hfov_deg {camera.hfov_deg:g}) is larger than the {frame_width_mm:g} x "
        f"{frame_height_mm:g} mm frame: lower standoff_mm or hfov_deg"
    )


def exposure_problems(mission: Mission, robot: RobotConfig) -> list[FieldProblem]:
    """Waypoints whose dwell is shorter than the camera's exposure, naming each dwell_s.

    A waypoint with ``dwell_s > 0`` is a stop for a picture; one without a dwell is
    passed through and takes none, so it cannot be too short. Empty when all fit.
    """
    exposure_s = robot.camera.exposure_s
    problems = []
    for index, waypoint in enumerate(mission.waypoints):
        if 0 < waypoint.dwell_s < exposure_s:
            problems.append(
                FieldProblem(
                    f"waypoints.{index}.dwell_s",
                    f"the dwell of {waypoint.dwell_s * 1000:g} ms is shorter than the camera's "
                    f"exposure of {robot.camera.exposure_ms:g} ms (robot camera.exposure_ms): "
                    "the picture would be taken while moving",
                )
            )
    return problems
