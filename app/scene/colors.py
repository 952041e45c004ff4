"""Colours of the scene, and the colour scale of the tension margin with its legend."""

from __future__ import annotations

import html
from typing import Literal

import numpy as np
from numpy.typing import NDArray

RGB = tuple[int, int, int]
# The colours a notice to operators may have (the ones viser's notifications take that
# the scene uses: blue tells, yellow refuses, red reports a failure, green confirms).
NoticeColor = Literal["blue", "yellow", "red", "green"]

CABLE_DRIVEN: RGB = (235, 110, 20)  # L2, L3: wound by the winches
CABLE_PASSIVE: RGB = (40, 120, 230)  # L1, L4: constant-force string pots
PREVIEW_CABLE_DRIVEN: RGB = (245, 190, 140)
PREVIEW_CABLE_PASSIVE: RGB = (150, 190, 245)
FRAME: RGB = (70, 75, 85)
ANCHOR: RGB = (30, 30, 35)
TUBE: RGB = (150, 155, 160)
MEMBRANE: RGB = (110, 112, 118)
PLATFORM: RGB = (250, 200, 40)
PREVIEW_PLATFORM: RGB = (120, 220, 120)
WAYPOINT: RGB = (200, 30, 140)
WAYPOINT_SELECTED: RGB = (255, 230, 0)
PATH_PLANNED: RGB = (20, 20, 20)
# Measured paths are white: no colour of the map's scale, the cables or the markers.
PATH_MEASURED: RGB = (255, 255, 255)  # live
PATH_REPLAYED: RGB = (255, 255, 255)  # a past run's
FOOTPRINT: RGB = (250, 204, 21)  # what each capture of the run saw (the page's tube ticks)
SEGMENT_BAD: RGB = (230, 20, 20)
SCALE: RGB = (235, 235, 235)  # the elevation scale's ticks
STATION: RGB = (0, 170, 200)  # the station's frame outline
INFEASIBLE_RGBA = (200, 40, 40, 70)  # where the platform cannot hold still

# Viridis, sampled at 9 points: a perceptual scale that reads in grey too.
_SCALE = np.array(
    [
        [68, 1, 84],
        [71, 44, 122],
        [59, 81, 139],
        [44, 113, 142],
        [33, 144, 141],
        [39, 173, 129],
        [92, 200, 99],
        [170, 220, 50],
        [253, 231, 37],
    ],
    dtype=np.float64,
)


def margin_colors(fraction: NDArray[np.float64]) -> NDArray[np.uint8]:
    """Colours (..., 3) uint8 of the scale at fractions in [0, 1] (clipped): 0 is the edge."""
    f = np.clip(np.nan_to_num(fraction, nan=0.0), 0.0, 1.0) * (len(_SCALE) - 1)
    low = np.floor(f).astype(np.int64)
    high = np.minimum(low + 1, len(_SCALE) - 1)
    t = (f - low)[..., None]
    rgb = _SCALE[low] * (1 - t) + _SCALE[high] * t
    return np.round(rgb).astype(np.uint8)


def css(rgb: RGB | NDArray[np.uint8]) -> str:
    r, g, b = (int(v) for v in rgb)
    return f"rgb({r},{g},{b})"


def mode_legend_html(low_hz: float, high_hz: float, feasible_percent: float) -> str:
    """The legend of the lowest-mode shading: the colour bar from ``low_hz`` to ``high_hz``."""
    stops = ", ".join(css(c) for c in margin_colors(np.linspace(0, 1, 9)))
    r, g, b, a = INFEASIBLE_RGBA
    middle = (low_hz + high_hz) / 2
    return (
        '<div style="font-size:12px;line-height:1.4;padding-right:14px">'
        "<div><b>Feasible area</b>: lowest natural frequency of the platform's sway "
        f"({html.escape(f'{feasible_percent:.0f}')}% of the frame; dark: sways slowest and "
        "longest after a stop)</div>"
        f'<div style="height:12px;border-radius:3px;background:linear-gradient(90deg,{stops})">'
        "</div>"
        '<div style="display:flex;justify-content:space-between">'
        f"<span>{low_hz:.1f} Hz</span><span>{middle:.1f} Hz</span><span>{high_hz:.1f} Hz</span>"
        "</div>"
        f'<div><span style="display:inline-block;width:12px;height:12px;vertical-align:middle;'
        f'background:rgba({r},{g},{b},{a / 255:.2f});border:1px solid #c66"></span> '
        "cannot hold still (a tension out of range or inside the edge margin)</div>"
        "</div>"
    )


def margin_legend_html(top_margin_n: float, feasible_percent: float) -> str:
    """A small legend: the colour bar from 0 N to ``top_margin_n`` and the infeasible swatch."""
    stops = ", ".join(css(c) for c in margin_colors(np.linspace(0, 1, 9)))
    r, g, b, a = INFEASIBLE_RGBA
    return (
        # Padded on the right: the last figure of the scale ("77 N") is not clipped.
        '<div style="font-size:12px;line-height:1.4;padding-right:14px">'
        "<div><b>Feasible area</b>: tension margin of T2, T3 to their limits "
        f"({html.escape(f'{feasible_percent:.0f}')}% of the frame)</div>"
        f'<div style="height:12px;border-radius:3px;background:linear-gradient(90deg,{stops})">'
        "</div>"
        '<div style="display:flex;justify-content:space-between">'
        f"<span>0 N</span><span>{top_margin_n / 2:.0f} N</span><span>{top_margin_n:.0f} N</span>"
        "</div>"
        f'<div><span style="display:inline-block;width:12px;height:12px;vertical-align:middle;'
        f'background:rgba({r},{g},{b},{a / 255:.2f});border:1px solid #c66"></span> '
        "cannot hold still (a tension out of range or inside the edge margin)</div>"
        f'<div><span style="color:{css(CABLE_DRIVEN)}">&#9644;</span> driven L2, L3 &nbsp; '
        f'<span style="color:{css(CABLE_PASSIVE)}">&#9644;</span> passive L1, L4</div>'
        "</div>"
    )
