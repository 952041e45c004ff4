"""A plan's summary and route, as ``PlanOut`` (app/api/schemas.py) sends them."""

from __future__ import annotations

from typing import Any

from pydantic import Field

from app.api.wire.base import WireOut


class PlanSummary(WireOut):
    """Peaks and margins of a checked plan (cdpr_core's ``Plan.summary``, less segments)."""

    plan_id: str
    mission_name: str
    profile: dict[str, Any] = Field(description="The mission's speed profile and limits")
    control_rate_hz: float
    duration_s: float
    n_samples: int
    n_waypoints: int
    n_segments: int
    path_length_mm: float
    peak_cable_speed_mm_s: dict[str, float] = Field(description="By cable: L2, L3")
    peak_cable_accel_mm_s2: dict[str, float] = Field(description="By cable: L2, L3")
    peak_sensor_speed_mm_s: dict[str, float] = Field(description="By string pot: L1, L4")
    tension_min_n: dict[str, float] = Field(description="By driven cable: T2, T3")
    tension_max_n: dict[str, float] = Field(description="By driven cable: T2, T3")
    lowest_tension_margin_n: float
    feasible: bool
    warnings: list[str]
    violations: list[dict[str, Any]] = Field(description="Segment, time, quantity, limit")
    station: dict[str, Any] | None = Field(description="Where the frame stood for the plan")
    targets: list[dict[str, Any]] = Field(description="Each waypoint in both forms")
    settle: dict[str, Any] | None = Field(description="Predicted sway and settle at the stops")


class PlanRoute(WireOut):
    """How the visiting order was found (POST /plans with ``order``)."""

    order: list[int] = Field(description="Indices into the waypoints given, 0 first")
    closed: bool
    method: str = Field(description="'as_given', 'exact' or 'local search'")
    given_time_s: float
    time_s: float
    time_saved_s: float
    nearest_neighbour_time_s: float | None = None
    lower_bound_s: float | None = None
    gap_s: float | None = None
    gap_fraction: float | None = None
    dwell_s: float | None = None
    n_defects: int | None = None
    exact_limit: int | None = None
    screened_out: list[list[int]] | None = None
    ordering_s: float | None = Field(None, description="Time spent seeking the order, s")


class SettleOptionOut(WireOut):
    """One profile kind x shaping: its plan's figures, or why it was refused."""

    kind: str
    shaping: str | None = Field(description="None, 'zv' or 'zvd'")
    duration_s: float | None
    time_to_last_sharp_s: float | None = Field(
        description="Start to the end of the last sharp picture, s (the plan's end without one)"
    )
    extra_hold_s: float | None = Field(description="Waiting beyond the dwells for a still platform")
    refused: str = Field(description="Why this combination cannot be planned; empty when it can")


class FastestToSharp(WireOut):
    """Which profile kind and shaping reach this plan's last sharp picture first."""

    compared: bool = Field(description="False for a mission over the compared waypoints")
    why: str | None = Field(None, description="Why the mission was not compared")
    kind: str | None = None
    shaping: str | None = None
    time_to_last_sharp_s: float | None = None
    this_plan_s: float | None = Field(None, description="This plan's own figure, s")
    options: list[SettleOptionOut] | None = None
