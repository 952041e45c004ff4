"""The ground truth of the simulated wall: butt welds and defects (missions/wall_defects.json).

A defect is placed the way a survey places it: wall, tube number, elevation (plant
datum, mm) and ``across_mm``, the signed offset from the tube's axis (positive towards
increasing u; beyond ``tube_od_mm / 2`` it is on the fin). The file is checked twice:
by itself (strict pydantic: kinds, sizes, unique ids) and against the plant (the
wall exists, the tube is on it, the elevation is on the wall, the offset stays
within half a pitch, a weld defect sits on a butt weld). Both name the field.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from cdpr_core import FieldProblem, InputError, MissionFileError, Plant
from cdpr_core._files import atomic_write_text, read_model
from cdpr_core._models import STRICT, printable_text

DEFECTS_SCHEMA_VERSION = 1
DEFECT_KINDS = ("crack", "pitting", "erosion_flat", "scale_patch", "bulge", "weld_defect")
DEFAULT_DEFECTS_FILE = Path(__file__).resolve().parents[2] / "missions" / "wall_defects.json"
# A weld defect lies on the bead or at its toe: within this of the weld's centre line, mm.
WELD_DEFECT_REACH_MM = 10.0


DefectKind = Literal["crack", "pitting", "erosion_flat", "scale_patch", "bulge", "weld_defect"]


class Defect(BaseModel):
    """One synthetic defect on a tube or a fin."""

    model_config = ConfigDict(
        **STRICT,
        json_schema_extra={
            "examples": [
                {
                    "id": "D3",
                    "kind": "pitting",
                    "wall": "rear",
                    "tube": 71,
                    "elevation_mm": 32650.0,
                    "across_mm": 9.6,
                    "size_mm": 14.0,
                }
            ]
        },
    )

    id: str = Field(min_length=1, max_length=40, description="Defect id, unique in the file")
    kind: DefectKind = Field(description=f"One of {', '.join(DEFECT_KINDS)}")
    wall: str = Field(min_length=1, max_length=50, description="Wall name (the plant file's)")
    tube: int = Field(ge=0, le=1_000_000, description="Tube number nearest to the defect")
    elevation_mm: float = Field(
        ge=-1_000_000, le=1_000_000, description="Elevation of the defect's centre, mm"
    )
    across_mm: float = Field(
        0.0,
        ge=-10_000,
        le=10_000,
        description="Signed offset from the tube's axis, towards increasing u, mm "
        "(beyond half the tube OD: on the fin)",
    )
    size_mm: float = Field(
        gt=0, le=1000, description="Length of a crack or weld defect, diameter of the others, mm"
    )
    orientation_deg: float | None = Field(
        None,
        ge=-180,
        le=180,
        description="Direction of the long axis from the u axis, degrees (absent: along the "
        "tube for a crack or an erosion flat, along the weld for a weld defect)",
    )
    note: str = Field("", max_length=500, description="Free text")

    @field_validator("id")
    @classmethod
    def _printable_id(cls, value: str) -> str:
        return printable_text(value)


class ButtWeld(BaseModel):
    """A circumferential butt weld across every tube of a wall, at one elevation."""

    model_config = STRICT

    wall: str = Field(min_length=1, max_length=50, description="Wall name")
    elevation_mm: float = Field(
        ge=-1_000_000, le=1_000_000, description="Elevation of the weld's centre line, mm"
    )


class WallDefects(BaseModel):
    """The ground-truth file: the seed of the wall's texture, its welds and defects."""

    model_config = STRICT

    schema_version: int = Field(
        DEFECTS_SCHEMA_VERSION, description="File format version; this console reads 1"
    )
    seed: int = Field(0, ge=0, le=2**32 - 1, description="Seed of textures and defect shapes")
    butt_welds: list[ButtWeld] = Field(default_factory=list, max_length=10_000)
    defects: list[Defect] = Field(default_factory=list, max_length=10_000)
    notes: str = Field("", max_length=2000, description="Free text: provenance")

    @field_validator("schema_version")
    @classmethod
    def _known_version(cls, value: int) -> int:
        if value != DEFECTS_SCHEMA_VERSION:
            raise ValueError(
                f"version {value} is not a known defects format (this console reads 1)"
            )
        return value

    @field_validator("defects")
    @classmethod
    def _unique_ids(cls, defects: list[Defect]) -> list[Defect]:
        ids = [defect.id for defect in defects]
        twice = sorted({name for name in ids if ids.count(name) > 1})
        if twice:
            raise ValueError(f"defect ids must be unique: {', '.join(map(repr, twice))} twice")
        return defects

    @classmethod
    def load(cls, path: str | os.PathLike[str], plant: Plant | None = None) -> WallDefects:
        """Read the file; with ``plant`` also check every place against it.

        A bad file raises MissionFileError naming the field (``defects.2.tube``).
        """
        found = read_model(cls, path)
        if plant is not None:
            problems = defect_problems(found, plant)
            if problems:
                raise MissionFileError(str(path), problems)
        return found

    def save(self, path: str | os.PathLike[str]) -> None:
        atomic_write_text(path, self.model_dump_json(indent=2, exclude_none=True) + "\n")

    def on_wall(self, wall: str) -> tuple[list[Defect], list[float]]:
        """The defects and the butt weld elevations of one wall."""
        defects = [d for d in self.defects if d.wall == wall]
        return defects, [w.elevation_mm for w in self.butt_welds if w.wall == wall]


def _problem(field: str, exc: InputError) -> FieldProblem:
    return FieldProblem(field, exc.problems[0].reason if exc.problems else str(exc))


def defect_problems(found: WallDefects, plant: Plant) -> list[FieldProblem]:
    """Every place in ``found`` that is not on the plant's walls, one problem per field."""
    problems: list[FieldProblem] = []
    welds: dict[str, list[float]] = {}
    for i, weld in enumerate(found.butt_welds):
        where = f"butt_welds.{i}"
        try:
            wall = plant.wall(weld.wall)
        except InputError as exc:
            problems.append(_problem(f"{where}.wall", exc))
            continue
        try:
            wall.check_elevation(np.array([weld.elevation_mm]))
        except InputError as exc:
            problems.append(_problem(f"{where}.elevation_mm", exc))
            continue
        welds.setdefault(wall.name, []).append(weld.elevation_mm)
    for i, defect in enumerate(found.defects):
        problems.extend(_place_problems(plant, defect, f"defects.{i}", welds))
    return problems


def _place_problems(
    plant: Plant, defect: Defect, where: str, welds: dict[str, list[float]]
) -> list[FieldProblem]:
    try:
        wall = plant.wall(defect.wall)
    except InputError as exc:
        return [_problem(f"{where}.wall", exc)]
    problems = []
    try:
        wall.tube_axis_u_mm(defect.tube)
    except InputError as exc:
        problems.append(_problem(f"{where}.tube", exc))
    try:
        wall.check_elevation(np.array([defect.elevation_mm]))
    except InputError as exc:
        problems.append(_problem(f"{where}.elevation_mm", exc))
    half_pitch = wall.tube_pitch_mm / 2
    if abs(defect.across_mm) > half_pitch + 1e-9:
        problems.append(
            FieldProblem(
                f"{where}.across_mm",
                f"{defect.across_mm:g} mm from tube {defect.tube}'s axis is past half the "
                f"pitch ({half_pitch:g} mm): that is the next tube's side, name that tube",
            )
        )
    if defect.kind == "weld_defect":
        near = [
            e
            for e in welds.get(wall.name, [])
            if abs(e - defect.elevation_mm) <= WELD_DEFECT_REACH_MM
        ]
        if not near:
            on = ", ".join(f"{e:g}" for e in sorted(welds.get(wall.name, []))) or "none"
            problems.append(
                FieldProblem(
                    f"{where}.elevation_mm",
                    f"a weld_defect at {defect.elevation_mm:g} mm is not on a butt weld of the "
                    f"{wall.name} wall (within {WELD_DEFECT_REACH_MM:g} mm; its welds: {on})",
                )
            )
    return problems
