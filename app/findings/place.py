"""Where a report's defect is on the wall: wall, tube, across_mm, elevation_mm.

The report carries them (its plan resolved every target at the run's station, issue 11).
A run recorded before stations were has None there, and stays so: deriving them from
today's station would place an old run's defects where the frame stands now.
"""

from __future__ import annotations

from typing import Any

PLACE_KEYS = ("wall", "tube", "across_mm", "elevation_mm")


def place_of(defect: dict[str, Any]) -> dict[str, Any]:
    """The report entry's wall place (None for each key it lacks)."""
    return {k: defect.get(k) for k in PLACE_KEYS}
