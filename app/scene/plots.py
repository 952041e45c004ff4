"""The plan's curves for uPlot: L2, L3 lengths and speeds (the paper's Figures 5 and 6)
and the driven tensions T2, T3 with their limits, decimated to a few hundred points."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from app.scene.colors import CABLE_DRIVEN, css
from app.scene.playback import decimation
from cdpr_core import Plan, RobotConfig

Array = NDArray[np.float64]
MAX_POINTS = 800
L2_COLOUR = css(CABLE_DRIVEN)
L3_COLOUR = "rgb(150,60,200)"
LIMIT_COLOUR = "rgb(200,30,30)"


@dataclass(frozen=True)
class PlotSpec:
    """One chart: its title, series configuration and data columns (x first)."""

    title: str
    series: tuple[dict[str, Any], ...]
    data: tuple[Array, ...]


def _series(label: str, colour: str, dash: bool = False) -> dict[str, Any]:
    entry: dict[str, Any] = {"label": label, "stroke": colour, "width": 1.5}
    if dash:
        entry["dash"] = (6.0, 4.0)
    return entry


TIME = {"label": "t (s)"}
SCALES = {"x": {"time": False}}


def _empty(n_series: int) -> tuple[Array, ...]:
    return tuple(np.zeros(2) for _ in range(n_series + 1))


def length_plot(plan: Plan | None) -> PlotSpec:
    series = (TIME, _series("L2 (mm)", L2_COLOUR), _series("L3 (mm)", L3_COLOUR))
    if plan is None:
        return PlotSpec("Cable lengths L2, L3 (mm)", series, _empty(2))
    idx = decimation(plan.t_s.size, MAX_POINTS)
    lengths = plan.cable_length_mm[idx]
    return PlotSpec(
        "Cable lengths L2, L3 (mm)", series, (plan.t_s[idx], lengths[:, 1], lengths[:, 2])
    )


def speed_plot(plan: Plan | None, robot: RobotConfig) -> PlotSpec:
    limit = robot.cable_speed_max_mm_s
    series = (
        TIME,
        _series("dL2/dt (mm/s)", L2_COLOUR),
        _series("dL3/dt (mm/s)", L3_COLOUR),
        _series(f"+{limit:g} limit", LIMIT_COLOUR, dash=True),
        _series(f"-{limit:g} limit", LIMIT_COLOUR, dash=True),
    )
    if plan is None:
        return PlotSpec("Cable speeds (mm/s)", series, _empty(4))
    idx = decimation(plan.t_s.size, MAX_POINTS)
    speeds = plan.cable_speed_mm_s[idx]
    ones = np.ones(idx.size)
    return PlotSpec(
        "Cable speeds (mm/s)",
        series,
        (plan.t_s[idx], speeds[:, 1], speeds[:, 2], limit * ones, -limit * ones),
    )


def tension_plot(plan: Plan | None, robot: RobotConfig) -> PlotSpec:
    series = (
        TIME,
        _series("T2 (N)", L2_COLOUR),
        _series("T3 (N)", L3_COLOUR),
        _series(f"min {robot.tension_min_n:g} N", LIMIT_COLOUR, dash=True),
        _series(f"max {robot.tension_max_n:g} N", LIMIT_COLOUR, dash=True),
    )
    if plan is None:
        return PlotSpec("Driven tensions T2, T3 (N)", series, _empty(4))
    idx = decimation(plan.t_s.size, MAX_POINTS)
    tension = np.nan_to_num(plan.tension_n[idx], posinf=robot.tension_max_n * 2, neginf=0.0)
    ones = np.ones(idx.size)
    return PlotSpec(
        "Driven tensions T2, T3 (N)",
        series,
        (
            plan.t_s[idx],
            tension[:, 0],
            tension[:, 1],
            robot.tension_min_n * ones,
            robot.tension_max_n * ones,
        ),
    )
