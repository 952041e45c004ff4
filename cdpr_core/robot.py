"""The robot file: frame geometry, platform, cable and winch limits, the camera.

The wall's tubes (pitch, diameter) are the plant's, not the robot's: they moved to the
plant file (``missions/plant.json``, each wall's ``tube_pitch_mm`` and ``tube_od_mm``).
An older robot file that still gives ``tube_pitch_mm`` or ``tube_diameter_mm`` loads;
they are ignored with a ``MovedToPlantWarning`` that says where they went.
"""

from __future__ import annotations

import os
import warnings
from typing import Any, Self

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator

from cdpr_core._files import atomic_write_text, read_model
from cdpr_core._models import STRICT
from cdpr_core.camera import CameraSpec, footprint_problem

GRAVITY_MM_S2 = 9810.0
# Robot-file fields that moved to the plant file, and where each went.
MOVED_TO_PLANT = {
    "tube_pitch_mm": "tube_pitch_mm",
    "tube_diameter_mm": "tube_od_mm",
}


class MovedToPlantWarning(UserWarning):
    """A robot file gives a field that now belongs to the plant file; it is ignored."""


class RobotConfig(BaseModel):
    """One installation of the planar cable robot (Hong & Tan 2020).

    Anchors, ordered L1..L4: P1 = (0, 0) bottom left (passive), P2 = (0, H) top
    left (driven), P3 = (W, H) top right (driven), P4 = (W, 0) bottom right
    (passive). The wall is z = 0, x right, y up, gravity along -y.

    The default 2000 x 1500 mm frame is an assumption: the paper's Figure 1,
    which carries the size, is missing; its example path spans x 200..1800 mm,
    y 700..1300 mm, which this frame contains with a 200 mm border.

    ``camera`` is the inspection camera (``cdpr_core.camera.CameraSpec``); a file
    without it gets the default camera and lens.
    """

    model_config = ConfigDict(
        **STRICT,
        json_schema_extra={"examples": [{"frame_width_mm": 2000.0, "frame_height_mm": 1500.0}]},
    )

    frame_width_mm: float = Field(
        2000.0, gt=0, le=100_000, description="W: distance between the left and right anchors, mm"
    )
    frame_height_mm: float = Field(
        1500.0, gt=0, le=100_000, description="H: distance between the bottom and top anchors, mm"
    )
    platform_mass_kg: float = Field(
        4.0, gt=0, le=1000, description="Camera platform mass, kg (a point mass)"
    )
    passive_force_n: float = Field(
        5.0, ge=0, le=10_000, description="Constant pull of each string-pot cable (L1, L4), N"
    )
    tension_min_n: float = Field(
        5.0, ge=0, description="Lowest allowed tension of a driven cable (slack below), N"
    )
    tension_max_n: float = Field(
        200.0, gt=0, le=100_000, description="Highest allowed tension of a driven cable, N"
    )
    drum_radius_mm: float = Field(30.0, gt=0, le=1000, description="Winch drum radius, mm")
    winch_torque_max_n_m: float = Field(
        10.0, gt=0, le=10_000, description="Peak torque of a winch motor at the drum, N m"
    )
    cable_speed_max_mm_s: float = Field(
        300.0, gt=0, le=100_000, description="Winch limit on |dL/dt| of L2 and L3, mm/s"
    )
    cable_accel_max_mm_s2: float = Field(
        600.0, gt=0, le=1_000_000, description="Winch limit on |d2L/dt2| of L2 and L3, mm/s^2"
    )
    servo_accel_headroom: float = Field(
        0.1,
        ge=0,
        lt=0.5,
        description="Fraction of cable_accel_max_mm_s2 that plans leave to the winch servo: "
        "its position loop accelerates the cable beyond its setpoint's acceleration while it "
        "catches up (up to 9 % with the simulated drive's tuning), and a servo clipped at the "
        "winch limit falls behind",
    )
    sensor_speed_max_mm_s: float = Field(
        1000.0, gt=0, le=100_000, description="String-pot limit on |dL/dt| of L1 and L4, mm/s"
    )
    edge_margin_mm: float = Field(
        100.0, ge=0, description="Keep-out band along every frame edge, mm"
    )
    home_x_mm: float = Field(1000.0, description="Home pose x (homing reference), mm")
    home_y_mm: float = Field(1000.0, description="Home pose y (homing reference), mm")
    cable_axial_stiffness_n: float = Field(
        1.5e5,
        le=1e15,
        description="EA of each driven cable (rope modulus times metallic area), N; a cable of "
        "length L is a spring of EA / L. Default: 2 mm 7x19 steel wire rope (robot.json notes)",
    )
    sway_damping_ratio: float = Field(
        0.02,
        description="Damping of the platform's sway as a fraction of critical (0 < zeta < 1); "
        "steel and fibre ropes are of the order of 0.01-0.03",
    )
    camera: CameraSpec = Field(
        default_factory=CameraSpec,
        description="The inspection camera (absent: the default camera and lens)",
    )
    notes: str = Field("", max_length=2000, description="Free text: assumptions, provenance")

    @field_validator("camera")
    @classmethod
    def _footprint_fits_the_frame(cls, camera: CameraSpec, info: ValidationInfo) -> CameraSpec:
        w, h = info.data.get("frame_width_mm"), info.data.get("frame_height_mm")
        if w is None or h is None:
            return camera  # the frame is already reported
        problem = footprint_problem(camera, w, h)
        if problem:
            raise ValueError(problem)
        return camera

    @model_validator(mode="before")
    @classmethod
    def _tubes_moved_to_the_plant(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        moved = [name for name in MOVED_TO_PLANT if name in data]
        if not moved:
            return data
        where = ", ".join(f"{name} -> {MOVED_TO_PLANT[name]}" for name in moved)
        warnings.warn(
            f"robot file: {' and '.join(moved)} ignored: the tubes belong to the wall now, in "
            f"the plant file (missions/plant.json, each wall's {where}); delete them here",
            MovedToPlantWarning,
            stacklevel=2,
        )
        return {k: v for k, v in data.items() if k not in MOVED_TO_PLANT}

    @field_validator("cable_axial_stiffness_n")
    @classmethod
    def _stiff_cable(cls, value: float) -> float:
        if value <= 0:
            raise ValueError(
                f"must be a positive axial stiffness EA in N, got {value:g}: a cable without "
                "stiffness cannot hold the platform (about 1.5e5 N for a 2 mm steel rope)"
            )
        return value

    @field_validator("sway_damping_ratio")
    @classmethod
    def _underdamped(cls, value: float) -> float:
        if value <= 0:
            raise ValueError(
                f"must be above 0, got {value:g}: an undamped platform would sway for ever "
                "(ropes give about 0.01-0.03)"
            )
        if value >= 1:
            raise ValueError(
                f"must be below 1, got {value:g}: the sway model assumes an underdamped "
                "platform (1 is critical damping, where it no longer sways); ropes give about "
                "0.01-0.03"
            )
        return value

    @model_validator(mode="after")
    def _geometry_is_possible(self) -> Self:
        w, h, m = self.frame_width_mm, self.frame_height_mm, self.edge_margin_mm
        if self.tension_min_n >= self.tension_max_n:
            raise ValueError(
                f"tension_min_n ({self.tension_min_n} N) must be below "
                f"tension_max_n ({self.tension_max_n} N)"
            )
        if 2 * m >= min(w, h):
            raise ValueError(f"edge_margin_mm ({m} mm) leaves no workspace in a {w} x {h} mm frame")
        if not (m <= self.home_x_mm <= w - m and m <= self.home_y_mm <= h - m):
            raise ValueError(
                f"home ({self.home_x_mm}, {self.home_y_mm}) mm is outside the frame "
                f"less its {m} mm margin"
            )
        return self

    @property
    def anchors_mm(self) -> NDArray[np.float64]:
        """Anchor positions P1..P4, shape (4, 2), mm."""
        w, h = self.frame_width_mm, self.frame_height_mm
        return np.array([[0.0, 0.0], [0.0, h], [w, h], [w, 0.0]])

    @property
    def planned_cable_accel_max_mm_s2(self) -> float:
        """The cable acceleration a plan may use: the winch limit less the servo's headroom."""
        return self.cable_accel_max_mm_s2 * (1.0 - self.servo_accel_headroom)

    @property
    def home_mm(self) -> NDArray[np.float64]:
        """Home position, shape (2,), mm."""
        return np.array([self.home_x_mm, self.home_y_mm])

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> RobotConfig:
        """Read a robot file; a bad one raises MissionFileError naming the field."""
        return read_model(cls, path)

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write atomically: a crash leaves the old file or the new one."""
        atomic_write_text(path, self.model_dump_json(indent=2) + "\n")
