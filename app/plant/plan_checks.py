"""What the dispatcher asks of the plant: was a plan made where the frame stands now, and
the plant's address of each defect a run records."""

from __future__ import annotations

from typing import Any

from cdpr_core import Plan, Station

ADDRESS_KEYS = ("x_mm", "y_mm", "wall", "tube", "across_mm", "elevation_mm")


def _where(station: Station) -> str:
    return (
        f"the {station.wall} wall at frame_origin_u_mm = {station.frame_origin_u_mm:g}, "
        f"frame_origin_elevation_mm = {station.frame_origin_elevation_mm:g}"
    )


def station_moved_words(plan: Plan, station: Station) -> str:
    """Why a plan made at another station is refused, and what to do."""
    assert plan.station is not None
    return (
        f"the frame moved since this plan was made: plan {plan.plan_id} was made for "
        f"{_where(plan.station)}, the frame now stands on {_where(station)}; "
        "plan again (POST /api/v1/plans) so its targets are where the plant says"
    )


def defect_address(plan: Plan, waypoint: int) -> dict[str, Any]:
    """Frame x/y and the plant's wall, tube, across_mm and elevation_mm of a waypoint
    (None where the plan was made without the plant)."""
    if waypoint >= len(plan.targets):
        wp = plan.waypoints[waypoint]
        return {"x_mm": wp.x_mm, "y_mm": wp.y_mm} | dict.fromkeys(ADDRESS_KEYS[2:])
    target = plan.targets[waypoint].to_dict()
    return {key: target[key] for key in ADDRESS_KEYS}
