"""The settle gate: is the platform still enough for a sharp picture now?

Pure functions of the measured positions (the string pots' estimate, ``DriveTrace.position_mm``)
and the camera spec; no clock, no drive. The dispatcher calls ``settle_gate`` on the recent
history each tick of a dwell and captures when it says ``sharp`` (or flags the capture after
its settle timeout); the bench replays whole runs with ``first_sharp_s``.

Blur of an exposure window is the path length of the platform over the window over the
camera's mm per pixel (``../shared/spec/INSPECTION.md``: the image only translates). The
gate asks that every exposure-long window of the history be sharp. A window at a turning
point of the sway hardly moves, so one window alone could pass while the next picture
blurs; give the gate half the lowest mode's period plus one exposure of history
(``history_s``), and its verdict holds for the next exposure too (the sway only decays).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import ArrayLike, NDArray

from cdpr_core import CameraSpec

Array = NDArray[np.float64]
Source = Literal["string pots", "model"]
# The sensors tell a blur of max_blur_px only when one step of their resolution is well
# below it; otherwise their quantization alone reads as motion (or hides it).
_RESOLUTION_FRACTION = 0.5


@dataclass(frozen=True)
class SettleVerdict:
    """sharp: every exposure window of the history blurs less than camera.max_blur_px;
    blur_px: the worst window's blur; source: 'string pots' when they can tell, 'model'
    when they are too coarse (then sharp is False and the caller waits the plan's
    predicted settle_s instead); reason: the verdict in words."""

    sharp: bool
    blur_px: float
    source: Source
    reason: str


def _checked(t_s: ArrayLike, position_mm: ArrayLike) -> tuple[Array, Array]:
    t = np.asarray(t_s, dtype=np.float64)
    p = np.asarray(position_mm, dtype=np.float64)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"t_s must be a 1-D array of at least 2 times, got shape {t.shape}")
    if p.shape != (t.size, 2):
        raise ValueError(f"position_mm must have shape ({t.size}, 2) like t_s, got {p.shape}")
    if not (np.isfinite(t).all() and np.isfinite(p).all()):
        raise ValueError("t_s and position_mm must be finite (NaN: the sensors meet no pose)")
    if (np.diff(t) <= 0).any():
        raise ValueError("t_s must increase strictly, sample by sample")
    return t, p


def sensors_can_tell(camera: CameraSpec, sensor_resolution_mm: float) -> bool:
    """True when one step of the sensors' resolution (or noise), mm, is at most half the
    camera's blur limit: only then can they tell a sharp picture from a blurred one."""
    return sensor_resolution_mm / camera.mm_per_px <= _RESOLUTION_FRACTION * camera.max_blur_px


def window_blur_px(t_s: ArrayLike, position_mm: ArrayLike, camera: CameraSpec) -> Array:
    """Blur of the exposure starting at each sample, px, (n,); NaN where the exposure runs
    past the last sample."""
    t, p = _checked(t_s, position_mm)
    path = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    tolerance = 1e-6 * float(np.min(np.diff(t)))  # whole cycles: 5 ms is 5 samples at 1 kHz
    end = np.searchsorted(t, t + camera.exposure_s - tolerance, side="left")
    inside = end < t.size
    blur = np.full(t.size, np.nan)
    blur[inside] = (path[end[inside]] - path[inside]) / camera.mm_per_px
    return blur


def settle_gate(
    t_s: ArrayLike,
    position_mm: ArrayLike,
    camera: CameraSpec,
    sensor_resolution_mm: float = 0.0,
) -> SettleVerdict:
    """Would a picture taken now be sharp, judged from the measured history?

    t_s (n,) s, strictly increasing, covering at least one exposure; position_mm (n, 2) mm
    from the string pots; sensor_resolution_mm: their quantization step (or noise), mm.
    Raises ValueError naming the argument for a history it cannot judge.
    """
    if not (math.isfinite(sensor_resolution_mm) and sensor_resolution_mm >= 0):
        raise ValueError(f"sensor_resolution_mm must be >= 0 mm, got {sensor_resolution_mm}")
    t, p = _checked(t_s, position_mm)
    span_s = float(t[-1] - t[0])
    if span_s < camera.exposure_s * (1 - 1e-9):
        raise ValueError(
            f"t_s covers {span_s * 1000:.3g} ms, shorter than the camera's "
            f"{camera.exposure_ms:g} ms exposure: give the gate at least one exposure"
        )
    limit = camera.max_blur_px
    resolution_px = sensor_resolution_mm / camera.mm_per_px
    if not sensors_can_tell(camera, sensor_resolution_mm):
        return SettleVerdict(
            False,
            math.nan,
            "model",
            f"the string pots resolve {sensor_resolution_mm:g} mm ({resolution_px:.2f} px), "
            f"too coarse to tell a {limit:g} px blur: wait the plan's predicted settle_s",
        )
    blur = window_blur_px(t, p, camera)
    worst = float(np.nanmax(blur))
    if worst < limit:
        return SettleVerdict(
            True,
            worst,
            "string pots",
            f"sharp: the platform moved {worst:.2f} px at most in any "
            f"{camera.exposure_ms:g} ms exposure of the last {span_s * 1000:.0f} ms "
            f"(limit {limit:g} px)",
        )
    return SettleVerdict(
        False,
        worst,
        "string pots",
        f"still swaying: {worst:.2f} px of motion in a {camera.exposure_ms:g} ms exposure, "
        f"above the {limit:g} px limit",
    )


def first_sharp_s(
    t_s: ArrayLike,
    position_mm: ArrayLike,
    camera: CameraSpec,
    from_s: float,
    history_s: float,
) -> float | None:
    """The first sample time >= from_s at which ``settle_gate`` over the last ``history_s``
    (at least one exposure) says sharp, or None when it never does in the record.

    Vectorized over every candidate time: the gate of each is the worst window blur over
    its history, a sliding maximum.
    """
    t, p = _checked(t_s, position_mm)
    history_s = max(history_s, camera.exposure_s)
    ts = float(np.min(np.diff(t)))
    blur = window_blur_px(t, p, camera)
    # windows that start in [now - history, now - exposure] lie inside the history
    starts = max(1, round((history_s - camera.exposure_s) / ts) + 1)
    lag = round(camera.exposure_s / ts)
    if blur.size < starts:
        return None
    worst = sliding_window_view(np.nan_to_num(blur, nan=np.inf), starts).max(axis=1)
    # worst[i] covers windows starting at samples i .. i + starts - 1; its gate time is the
    # end of the last of them, sample i + starts - 1 + lag.
    now = np.arange(worst.size) + starts - 1 + lag
    ok = (worst < camera.max_blur_px) & (now < t.size)
    ok &= t[np.minimum(now, t.size - 1)] >= from_s
    hits = np.flatnonzero(ok)
    return None if hits.size == 0 else float(t[now[hits[0]]])
