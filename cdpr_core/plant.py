"""The plant file: walls, tube numbers, elevations, and where the robot's frame stands.

Three coordinate systems (``docs/plant.md`` draws them):

- wall: ``u`` mm along the wall from its left edge, as seen by the robot facing
  the wall; elevation in mm of the plant datum. Tube n has its axis at ``u_n``.
- frame: ``x``, ``y`` mm, P1 = (0, 0) the bottom left anchor, y up.
- the station joins them: ``u = frame_origin_u_mm + x``,
  ``elevation = frame_origin_elevation_mm + y``.

Tube axes: ``u_n = tube_1_axis_u_mm + (n - first_tube_number) * tube_pitch_mm``
for ``left_to_right``; for ``right_to_left`` ``tube_1_axis_u_mm`` is measured
from the right edge, ``u_n = width_mm - (that)``. A point is on a tube when
``|u - u_n| <= tube_od_mm / 2`` for the nearest n, else on the fin (membrane)
between n and its neighbour. Numbering origin and direction always come from
the file, never from code: plants differ.

Every conversion is vectorized over leading axes (numpy broadcasting).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError, ValidationInfo, field_validator

from cdpr_core._files import atomic_write_text, problems_from_validation, read_model
from cdpr_core._models import STRICT, printable_text
from cdpr_core.errors import FieldProblem, InputError, MissionFileError
from cdpr_core.robot import RobotConfig

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

PLANT_SCHEMA_VERSION = 1
NUMBERINGS = ("left_to_right", "right_to_left")
# A kilometre: a plant coordinate beyond it is a typo, not a place.
MAX_PLANT_MM = 1_000_000.0
# Rounding of sums of pitches and of station offsets is far below this; a real misfit is mm.
_FIT_TOLERANCE_MM = 1e-6


class Wall(BaseModel):
    """One tube wall of the boiler, seen by the robot facing it."""

    model_config = ConfigDict(
        **STRICT,
        json_schema_extra={
            "examples": [
                {
                    "name": "rear",
                    "width_mm": 12000,
                    "tube_count": 157,
                    "tube_pitch_mm": 76.2,
                    "tube_od_mm": 63.5,
                    "first_tube_number": 1,
                    "numbering": "left_to_right",
                    "tube_1_axis_u_mm": 56.4,
                    "elevation_bottom_mm": 8000,
                    "elevation_top_mm": 48000,
                }
            ]
        },
    )

    name: str = Field(min_length=1, max_length=50, description="Wall name, e.g. 'rear'")
    width_mm: float = Field(
        gt=0, le=MAX_PLANT_MM, description="Width of the wall, from its left edge to its right, mm"
    )
    tube_count: int = Field(ge=1, le=100_000, description="Number of tubes across the wall")
    tube_pitch_mm: float = Field(
        gt=0, le=10_000, description="Centre distance of adjacent tubes, mm"
    )
    tube_od_mm: float = Field(gt=0, le=10_000, description="Outer diameter of a tube, mm")
    first_tube_number: int = Field(
        1, ge=0, le=1_000_000, description="Number of the first tube (usually 1)"
    )
    numbering: Literal["left_to_right", "right_to_left"] = Field(
        description="Direction of increasing tube numbers, as seen by the robot facing the wall"
    )
    tube_1_axis_u_mm: float = Field(
        ge=0,
        le=MAX_PLANT_MM,
        description="Distance of the first-numbered tube's axis from the wall's left edge "
        "(left_to_right) or from its right edge (right_to_left), mm",
    )
    elevation_bottom_mm: float = Field(
        ge=-MAX_PLANT_MM,
        le=MAX_PLANT_MM,
        description="Elevation of the wall's bottom, plant datum, mm",
    )
    elevation_top_mm: float = Field(
        ge=-MAX_PLANT_MM,
        le=MAX_PLANT_MM,
        description="Elevation of the wall's top, plant datum, mm",
    )

    @field_validator("name")
    @classmethod
    def _printable_name(cls, value: str) -> str:
        return printable_text(value)

    @field_validator("tube_od_mm")
    @classmethod
    def _tubes_do_not_overlap(cls, value: float, info: ValidationInfo) -> float:
        pitch = info.data.get("tube_pitch_mm")
        if pitch is not None and value > pitch:
            raise ValueError(
                f"tube_od_mm ({value} mm) exceeds tube_pitch_mm ({pitch} mm): tubes would overlap"
            )
        return value

    @field_validator("tube_1_axis_u_mm")
    @classmethod
    def _tubes_fit_the_width(cls, value: float, info: ValidationInfo) -> float:
        data = info.data
        needed = ("width_mm", "tube_count", "tube_pitch_mm", "tube_od_mm")
        if any(name not in data for name in needed):
            return value  # an earlier field is already reported
        width, count = data["width_mm"], data["tube_count"]
        pitch, radius = data["tube_pitch_mm"], data["tube_od_mm"] / 2
        if value - radius < -_FIT_TOLERANCE_MM:
            raise ValueError(
                f"tube_1_axis_u_mm ({value} mm) is less than half tube_od_mm ({radius} mm): "
                "the first tube would stick out of the wall's edge"
            )
        end = value + (count - 1) * pitch + radius
        if end > width + _FIT_TOLERANCE_MM:
            raise ValueError(
                f"{count} tubes at {pitch} mm pitch from tube_1_axis_u_mm = {value} mm reach "
                f"{end:.3f} mm, past width_mm ({width} mm): tube_count, tube_pitch_mm, "
                "tube_1_axis_u_mm and width_mm do not fit together"
            )
        return value

    @field_validator("elevation_top_mm")
    @classmethod
    def _top_above_bottom(cls, value: float, info: ValidationInfo) -> float:
        bottom = info.data.get("elevation_bottom_mm")
        if bottom is not None and value <= bottom:
            raise ValueError(
                f"elevation_top_mm ({value} mm) must be above elevation_bottom_mm ({bottom} mm)"
            )
        return value

    @property
    def last_tube_number(self) -> int:
        return self.first_tube_number + self.tube_count - 1

    @property
    def u_step(self) -> float:
        """+1 where tube numbers grow along u (left_to_right), -1 where they shrink."""
        return 1.0 if self.numbering == "left_to_right" else -1.0

    @property
    def first_axis_u_mm(self) -> float:
        """u of the first-numbered tube's axis, from the left edge, mm."""
        if self.numbering == "left_to_right":
            return self.tube_1_axis_u_mm
        return self.width_mm - self.tube_1_axis_u_mm

    def _axis_u_of_index(self, index: ArrayLike) -> Array:
        # The one formula for u_n, shared by both directions so that they round-trip.
        offset = np.asarray(index, dtype=np.float64) * self.tube_pitch_mm
        axis: Array = self.first_axis_u_mm + self.u_step * offset
        return axis

    def tube_axis_u_mm(self, tube: ArrayLike, field: str = "tube") -> Array:
        """u of the axes of tube numbers (any shape, whole numbers), mm.

        A number outside the wall's range raises InputError naming the tube.
        """
        index = as_tube_numbers(tube, field) - self.first_tube_number
        bad = (index < 0) | (index >= self.tube_count)
        if bad.any():
            first = int(index[bad].flat[0]) + self.first_tube_number
            more = f" (and {int(bad.sum()) - 1} more)" if bad.sum() > 1 else ""
            raise InputError(
                f"tube {first}{more} is not on the {self.name} wall: its tubes are numbered "
                f"{self.first_tube_number}..{self.last_tube_number}",
                field=field,
            )
        return self._axis_u_of_index(index)

    def check_elevation(self, elevation_mm: Array, field: str = "elevation_mm") -> None:
        """Refuse elevations off the wall, naming the first one in metres."""
        low = elevation_mm < self.elevation_bottom_mm - _FIT_TOLERANCE_MM
        high = elevation_mm > self.elevation_top_mm + _FIT_TOLERANCE_MM
        if low.any() or high.any():
            value = float(elevation_mm[low | high].flat[0])
            raise InputError(
                f"EL {value / 1000:.3f} m is off the {self.name} wall, which spans "
                f"EL {self.elevation_bottom_mm / 1000:.3f}..{self.elevation_top_mm / 1000:.3f} m",
                field=field,
            )


class Station(BaseModel):
    """Where the frame stands now: P1's position on one wall."""

    model_config = ConfigDict(
        **STRICT,
        json_schema_extra={
            "examples": [
                {"wall": "rear", "frame_origin_u_mm": 5000, "frame_origin_elevation_mm": 31500}
            ]
        },
    )

    wall: str = Field(min_length=1, max_length=50, description="Name of the wall the frame is on")
    frame_origin_u_mm: float = Field(
        ge=-MAX_PLANT_MM, le=MAX_PLANT_MM, description="u of P1 (bottom left anchor), mm"
    )
    frame_origin_elevation_mm: float = Field(
        ge=-MAX_PLANT_MM, le=MAX_PLANT_MM, description="Elevation of P1, plant datum, mm"
    )


class Plant(BaseModel):
    """The plant file: the boiler's walls and the station the frame stands at."""

    model_config = ConfigDict(**STRICT)

    schema_version: int = Field(
        PLANT_SCHEMA_VERSION,
        description=f"File format version; this console reads {PLANT_SCHEMA_VERSION}",
    )
    plant: str = Field(min_length=1, max_length=100, description="Plant name, e.g. 'Unit 2 boiler'")
    walls: list[Wall] = Field(min_length=1, max_length=100, description="The tube walls")
    station: Station = Field(description="Where the robot's frame stands now")
    notes: str = Field("", max_length=2000, description="Free text: assumptions, provenance")

    @field_validator("schema_version")
    @classmethod
    def _known_version(cls, value: int) -> int:
        if value > PLANT_SCHEMA_VERSION:
            raise ValueError(
                f"version {value} is newer than this console understands "
                f"({PLANT_SCHEMA_VERSION}); update the console to open it"
            )
        if value < 1:
            raise ValueError(f"version {value} is not a known plant format")
        return value

    @field_validator("plant")
    @classmethod
    def _printable_name(cls, value: str) -> str:
        return printable_text(value)

    @field_validator("walls")
    @classmethod
    def _unique_names(cls, walls: list[Wall]) -> list[Wall]:
        names = [wall.name for wall in walls]
        twice = sorted({name for name in names if names.count(name) > 1})
        if twice:
            raise ValueError(f"wall names must be unique: {', '.join(map(repr, twice))} twice")
        return walls

    @field_validator("station")
    @classmethod
    def _station_on_a_wall(cls, station: Station, info: ValidationInfo) -> Station:
        walls: list[Wall] | None = info.data.get("walls")
        if walls is None:
            return station  # the walls are already reported
        by_name = {wall.name: wall for wall in walls}
        wall = by_name.get(station.wall)
        if wall is None:
            raise ValueError(
                f"wall {station.wall!r} is not a wall of this plant "
                f"(its walls: {', '.join(by_name)})"
            )
        # Without the robot only P1 can be checked here; check_station checks the whole frame.
        if not 0 <= station.frame_origin_u_mm <= wall.width_mm:
            raise ValueError(
                f"frame_origin_u_mm ({station.frame_origin_u_mm} mm) puts P1 off the "
                f"{wall.name} wall (u 0..{wall.width_mm:g} mm)"
            )
        if (
            not wall.elevation_bottom_mm
            <= station.frame_origin_elevation_mm
            <= (wall.elevation_top_mm)
        ):
            raise ValueError(
                f"frame_origin_elevation_mm ({station.frame_origin_elevation_mm} mm) puts P1 "
                f"off the {wall.name} wall (EL {wall.elevation_bottom_mm:g}.."
                f"{wall.elevation_top_mm:g} mm)"
            )
        return station

    def wall(self, name: str, field: str = "wall") -> Wall:
        """The wall of that name; an unknown one raises InputError naming ``field``."""
        for wall in self.walls:
            if wall.name == name:
                return wall
        names = ", ".join(wall.name for wall in self.walls)
        raise InputError(
            f"{name!r} is not a wall of {self.plant} (its walls: {names})", field=field
        )

    @property
    def station_wall(self) -> Wall:
        return self.wall(self.station.wall, "station.wall")

    def with_station(self, station: Station, robot: RobotConfig | None = None) -> Plant:
        """This plant with the frame moved to ``station``, validated like a file.

        Raises InputError naming the station's field when the station is not on a
        wall, or (with the robot) when the frame would stick out of the wall.
        """
        try:
            moved = Plant.model_validate({**self.model_dump(), "station": station.model_dump()})
        except ValidationError as exc:
            raise InputError(problems_from_validation(exc)) from exc
        if robot is not None:
            check_station(moved, robot)
        return moved

    @classmethod
    def load(cls, path: str | os.PathLike[str], robot: RobotConfig | None = None) -> Plant:
        """Read a plant file; a bad one raises MissionFileError naming the field.

        With ``robot``, the station is also checked to keep that robot's frame on the wall.
        """
        plant = read_model(cls, path)
        if robot is not None:
            problems = station_problems(plant, robot)
            if problems:
                raise MissionFileError(str(path), problems)
        return plant

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write atomically: a crash leaves the old file or the new one."""
        atomic_write_text(path, self.model_dump_json(indent=2) + "\n")


def station_problems(
    plant: Plant, robot: RobotConfig, station: Station | None = None
) -> list[FieldProblem]:
    """Where the robot's frame would stick out of its wall at ``station`` (default: the
    plant's), one problem per side, naming the station's field; empty when it fits."""
    station = plant.station if station is None else station
    wall = plant.wall(station.wall, "station.wall")
    u0, e0 = station.frame_origin_u_mm, station.frame_origin_elevation_mm
    w, h = robot.frame_width_mm, robot.frame_height_mm
    problems = []
    field_u, field_e = "station.frame_origin_u_mm", "station.frame_origin_elevation_mm"
    if u0 < 0:
        problems.append(
            FieldProblem(field_u, f"{u0:g} mm puts P1 {-u0:g} mm left of the {wall.name} wall")
        )
    elif u0 + w > wall.width_mm:
        problems.append(
            FieldProblem(
                field_u,
                f"the {w:g} mm wide frame at {u0:g} mm reaches u = {u0 + w:g} mm, "
                f"{u0 + w - wall.width_mm:g} mm past the {wall.name} wall's right edge "
                f"(width_mm {wall.width_mm:g}); at most {wall.width_mm - w:g} mm",
            )
        )
    if e0 < wall.elevation_bottom_mm:
        problems.append(
            FieldProblem(
                field_e,
                f"{e0:g} mm puts P1 {wall.elevation_bottom_mm - e0:g} mm below the "
                f"{wall.name} wall's bottom (elevation_bottom_mm {wall.elevation_bottom_mm:g})",
            )
        )
    elif e0 + h > wall.elevation_top_mm:
        problems.append(
            FieldProblem(
                field_e,
                f"the {h:g} mm high frame at {e0:g} mm reaches EL {(e0 + h) / 1000:.3f} m, "
                f"{e0 + h - wall.elevation_top_mm:g} mm above the {wall.name} wall's top "
                f"(elevation_top_mm {wall.elevation_top_mm:g}); at most "
                f"{wall.elevation_top_mm - h:g} mm",
            )
        )
    return problems


def check_station(plant: Plant, robot: RobotConfig, station: Station | None = None) -> None:
    """Raise InputError naming the field when the frame would stick out of its wall."""
    problems = station_problems(plant, robot, station)
    if problems:
        raise InputError(problems)


# --- conversions -----------------------------------------------------------------------


def as_tube_numbers(tube: ArrayLike, field: str) -> IntArray:
    """Tube numbers as int64 (any shape); integral floats pass, anything else is refused."""
    arr = np.asarray(tube)
    if arr.dtype.kind in "iu":
        return arr.astype(np.int64)
    if arr.dtype.kind == "f":
        finite = np.isfinite(arr)
        if finite.all() and (arr == np.round(arr)).all() and (np.abs(arr) < 2**53).all():
            return arr.astype(np.int64)
        bad = arr[~finite | (arr != np.round(arr))].flat[0] if arr.size else arr
        raise InputError(f"tube numbers are whole numbers, got {bad}", field=field)
    raise InputError(f"tube numbers are whole numbers, got {arr.dtype} values", field=field)


def as_finite(value: ArrayLike, field: str) -> Array:
    """A float64 array of ``value``; NaN, infinity or non-numbers raise InputError."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"must be numbers: {exc}", field=field) from exc
    if not np.isfinite(arr).all():
        raise InputError("must be finite (NaN or infinity found)", field=field)
    return arr


def broadcast_named(**arrays: NDArray[Any]) -> list[NDArray[Any]]:
    """np.broadcast_arrays, with a failure in words naming the arrays and their shapes."""
    try:
        return list(np.broadcast_arrays(*arrays.values()))
    except ValueError as exc:
        shapes = ", ".join(f"{name} {arr.shape}" for name, arr in arrays.items())
        raise InputError(f"shapes do not broadcast: {shapes}", field=next(iter(arrays))) from exc


def _on_station_wall(plant: Plant, wall: str) -> Wall:
    target = plant.wall(wall)
    if target.name != plant.station.wall:
        raise InputError(
            f"the frame stands on the {plant.station.wall} wall, not on the {target.name} wall: "
            "move the station there first",
            field="wall",
        )
    return target


def wall_to_frame_mm(
    plant: Plant,
    wall: str,
    tube: ArrayLike,
    elevation_mm: ArrayLike,
    across_mm: ArrayLike = 0.0,
) -> Array:
    """Frame x/y of points given by tube number and elevation, shape (..., 2), mm.

    ``tube`` (whole numbers), ``elevation_mm`` (plant datum) and ``across_mm`` (signed
    offset from the tube axis, positive towards increasing u) broadcast together to
    shape (...). Raises InputError naming the field for an unknown wall, a wall the
    frame does not stand on, a tube number outside the wall's range, an elevation off
    the wall, or a value that is not finite.
    """
    target = _on_station_wall(plant, wall)
    axis_u = target.tube_axis_u_mm(tube)
    elevation = as_finite(elevation_mm, "elevation_mm")
    target.check_elevation(elevation)
    across = as_finite(across_mm, "across_mm")
    axis_u, elevation, across = broadcast_named(
        tube=axis_u, elevation_mm=elevation, across_mm=across
    )
    station = plant.station
    x = (axis_u + across) - station.frame_origin_u_mm
    y = elevation - station.frame_origin_elevation_mm
    return np.stack([x, y], axis=-1)


@dataclass(frozen=True)
class WallPoint:
    """Frame points in the plant's words; every array has the broadcast shape (...).

    ``tube`` is the nearest tube's number and ``across_mm`` the signed distance from its
    axis (positive towards increasing u); ``on_tube`` is ``|across_mm| <= tube_od_mm / 2``,
    otherwise the point is on the fin between the two tubes ``fin_tubes`` (..., 2),
    ascending. Between the outermost tube and the wall's edge there is no second tube:
    there both entries are the outermost tube. ``on_wall`` is False where u or the
    elevation lie beyond the wall's edges.
    """

    wall: str
    tube: IntArray
    across_mm: Array
    elevation_mm: Array
    u_mm: Array
    on_tube: NDArray[np.bool_]
    fin_tubes: IntArray
    on_wall: NDArray[np.bool_]


def frame_to_wall(plant: Plant, x_mm: ArrayLike, y_mm: ArrayLike) -> WallPoint:
    """The plant's address of frame points (x, y), broadcast together, mm."""
    x, y = broadcast_named(x_mm=as_finite(x_mm, "x_mm"), y_mm=as_finite(y_mm, "y_mm"))
    wall, station = plant.station_wall, plant.station
    u = station.frame_origin_u_mm + x
    elevation = station.frame_origin_elevation_mm + y
    step = wall.u_step
    index = np.clip(
        np.rint((u - wall.first_axis_u_mm) / (step * wall.tube_pitch_mm)), 0, wall.tube_count - 1
    ).astype(np.int64)
    across = u - wall._axis_u_of_index(index)
    on_tube = np.abs(across) <= wall.tube_od_mm / 2
    # The neighbour on the point's side: u grows with the index when step is +1.
    neighbour = index + np.where(across >= 0, 1, -1) * int(step)
    neighbour = np.where((neighbour >= 0) & (neighbour < wall.tube_count), neighbour, index)
    fin = np.sort(np.stack([index, neighbour], axis=-1), axis=-1) + wall.first_tube_number
    # A point given on the wall's edge comes back within rounding of it: still on the wall.
    tol = _FIT_TOLERANCE_MM
    on_wall = (
        (u >= -tol)
        & (u <= wall.width_mm + tol)
        & (elevation >= wall.elevation_bottom_mm - tol)
        & (elevation <= wall.elevation_top_mm + tol)
    )
    return WallPoint(
        wall=wall.name,
        tube=index + wall.first_tube_number,
        across_mm=across,
        elevation_mm=elevation,
        u_mm=u,
        on_tube=on_tube,
        fin_tubes=fin,
        on_wall=on_wall,
    )


def elevation_words(elevation_mm: float) -> str:
    """'EL 32.514 m': plant elevations are shown in metres to the millimetre."""
    return f"EL {elevation_mm / 1000:.3f} m"


def describe_point(plant: Plant, x_mm: float, y_mm: float) -> str:
    """One frame point in the plant's words: 'rear · tube 87 · EL 32.514 m',
    'rear · fin between 86 and 87 · EL 32.514 m'."""
    point = frame_to_wall(plant, float(x_mm), float(y_mm))
    wall = plant.station_wall
    u, elevation = float(point.u_mm), float(point.elevation_mm)
    tube = int(point.tube)
    low, high = (int(n) for n in point.fin_tubes)
    if u < 0:
        where = f"off the wall, {distance_words(-u)} left of its left edge"
    elif u > wall.width_mm:
        where = f"off the wall, {distance_words(u - wall.width_mm)} right of its right edge"
    elif bool(point.on_tube):
        where = f"tube {tube}"
    elif low != high:
        where = f"fin between {low} and {high}"
    else:
        where = f"beside tube {tube}, at the wall's edge"
    height = elevation_words(elevation)
    if elevation < wall.elevation_bottom_mm:
        height += " (below the wall)"
    elif elevation > wall.elevation_top_mm:
        height += " (above the wall)"
    return f"{wall.name} · {where} · {height}"


def distance_words(mm: float) -> str:
    return f"{mm / 1000:.1f} m" if mm >= 1000 else f"{mm:.0f} mm"
