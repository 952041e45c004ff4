"""Where a report's defect is on the wall: wall, tube, across_mm, elevation_mm.

The plant branch (issue 11) adds these keys to each report defect; until then, and for
reports that lack them, they are derived here from the defect's target with the plant
file's current station. This is the one place that does it (replace by the report's keys
once every report carries them).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cdpr_core import Plant, frame_to_wall

PLACE_KEYS = ("wall", "tube", "across_mm", "elevation_mm")


def load_plant(path: Path) -> Plant | None:
    """The plant file, or None when there is none (reports then carry no wall place)."""
    return Plant.load(path) if path.is_file() else None


def place_of(defect: dict[str, Any], plant: Plant | None) -> dict[str, Any]:
    """The report entry's own wall place when it has one, else its target's in ``plant``."""
    if all(defect.get(k) is not None for k in PLACE_KEYS):
        return {k: defect[k] for k in PLACE_KEYS}
    target = defect.get("target_mm")
    if plant is None or target is None:
        return dict.fromkeys(PLACE_KEYS)
    point = frame_to_wall(plant, float(target[0]), float(target[1]))
    return {
        "wall": point.wall,
        "tube": int(point.tube),
        "across_mm": round(float(point.across_mm), 3),
        "elevation_mm": round(float(point.elevation_mm), 3),
    }
