"""Jerk-limited rest-to-rest profiles ("S-curves") along a straight segment.

Seven phases: jerk +j, constant acceleration, jerk -j, cruise, jerk -j,
constant deceleration, jerk +j. The shorter cases: no cruise when the segment
is too short to reach v_max, and no constant-acceleration phase either when it
is too short to reach a_max. With T_j the jerk time, T_a the whole
acceleration time (jerk phases included) and T_v the cruise time, the duration
is T = 2 T_a + T_v, the known time-optimal value for |v| <= v_max,
|a| <= a_max, |jerk| <= j_max (Biagiotti & Melchiorri, Trajectory Planning
for Automatic Machines and Robots, 2008, section 3.4):

- v_max reached (D >= v_max T_a): a_peak = min(a_max, sqrt(v_max j_max)),
  T_j = a_peak / j_max, T_a = T_j + v_max / a_peak, T_v = D / v_max - T_a;
- else, a_max reached (D >= 2 a_max^3 / j_max^2): T_j = a_max / j_max,
  T_a = (T_j + sqrt(T_j^2 + 4 D / a_max)) / 2, T_v = 0;
- else: T_j = (D / (2 j_max))^(1/3), T_a = 2 T_j, T_v = 0.

The profile is symmetric: s(t) = D - s(T - t) for the second half, which puts
the end exactly on D.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_core.errors import InputError

if TYPE_CHECKING:
    from cdpr_core.mission import ProfileSpec
    from cdpr_core.profiles import Profile
    from cdpr_core.robot import RobotConfig

Array = NDArray[np.float64]


def s_curve_params(
    distance_mm: Array, v_max_mm_s: float, a_max_mm_s2: float, j_max_mm_s3: float
) -> tuple[Array, Array, Array]:
    """Jerk time T_j, acceleration time T_a and cruise time T_v (s), elementwise over D (K,)."""
    d = np.asarray(distance_mm, dtype=np.float64)
    v, a, j = v_max_mm_s, a_max_mm_s2, j_max_mm_s3
    a_peak = min(a, math.sqrt(v * j))
    tj_cruise = a_peak / j
    ta_cruise = tj_cruise + v / a_peak
    cruise = d >= v * ta_cruise
    full_accel = d >= 2 * a**3 / j**2
    tj_short = np.cbrt(d / (2 * j))
    tj_accel = a / j
    ta_accel = 0.5 * (tj_accel + np.sqrt(tj_accel**2 + 4 * d / a))
    tj = np.where(cruise, tj_cruise, np.where(full_accel, tj_accel, tj_short))
    ta = np.where(cruise, ta_cruise, np.where(full_accel, ta_accel, 2 * tj_short))
    tv = np.where(cruise, d / v - ta_cruise, 0.0)
    return tj, ta, np.maximum(tv, 0.0)


@dataclass(frozen=True)
class SCurve:
    """A symmetric jerk-limited rest-to-rest profile covering ``distance_mm``.

    jerk_time_s T_j, accel_time_s T_a (the whole acceleration phase, both jerk
    phases included) and cruise_time_s T_v; the jerk is ``jerk_mm_s3``.
    """

    distance_mm: float
    jerk_mm_s3: float
    jerk_time_s: float
    accel_time_s: float
    cruise_time_s: float

    @property
    def duration_s(self) -> float:
        return 2 * self.accel_time_s + self.cruise_time_s

    @property
    def peak_accel_mm_s2(self) -> float:
        return self.jerk_mm_s3 * self.jerk_time_s

    @property
    def peak_speed_mm_s(self) -> float:
        """Cruise speed: a_peak (T_a - T_j), which is D / (T_a + T_v)."""
        return self.distance_mm / (self.accel_time_s + self.cruise_time_s)

    def _half(self, tau: Array) -> tuple[Array, Array, Array]:
        """s, v, a at time tau (0 <= tau <= T / 2) of the accelerating half."""
        j, tj, ta = self.jerk_mm_s3, self.jerk_time_s, self.accel_time_s
        a_peak, v_peak = self.peak_accel_mm_s2, self.peak_speed_mm_s
        rise = tau < tj
        flat = (tau >= tj) & (tau < ta - tj)
        fall = (tau >= ta - tj) & (tau <= ta)
        left = ta - tau  # time to the end of the acceleration phase
        dt = tau - tj
        s_tj, v_tj = j * tj**3 / 6, j * tj**2 / 2
        s = np.select(
            [rise, flat, fall],
            [
                j * tau**3 / 6,
                s_tj + v_tj * dt + 0.5 * a_peak * dt**2,
                v_peak * ta / 2 - v_peak * left + j * left**3 / 6,
            ],
            v_peak * ta / 2 + v_peak * (tau - ta),
        )
        v = np.select(
            [rise, flat, fall],
            [j * tau**2 / 2, v_tj + a_peak * dt, v_peak - j * left**2 / 2],
            v_peak,
        )
        a = np.select([rise, flat, fall], [j * tau, np.full_like(tau, a_peak), j * left], 0.0)
        return s, v, a

    def evaluate(self, t_s: ArrayLike) -> tuple[Array, Array, Array]:
        """s (mm), ds/dt (mm/s), d2s/dt2 (mm/s^2) at times t_s (any shape); at rest outside."""
        t = np.clip(np.asarray(t_s, dtype=np.float64), 0.0, self.duration_s)
        second = t > self.duration_s / 2
        s, v, a = self._half(np.where(second, self.duration_s - t, t))
        return np.where(second, self.distance_mm - s, s), v, np.where(second, -a, a)

    def limited_by_for(self, duration_s: float) -> tuple[str, ...]:
        """The phases in words, times for the profile slowed to last ``duration_s``."""
        k = duration_s / self.duration_s
        tj, ta, tv = self.jerk_time_s, self.accel_time_s, self.cruise_time_s
        edges = np.cumsum([0.0, tj, ta - 2 * tj, tj, tv, tj, ta - 2 * tj, tj]) * k
        names = ("j_max", "a_max", "j_max", "v_max", "j_max", "a_max", "j_max")
        return tuple(
            f"limited by {name} from {edges[i]:.2f} to {edges[i + 1]:.2f} s"
            for i, name in enumerate(names)
            if edges[i + 1] - edges[i] > 1e-9 * duration_s
        )

    @property
    def limited_by(self) -> tuple[str, ...]:
        return self.limited_by_for(self.duration_s)


def _positive(value: float, name: str) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise InputError(f"must be a positive finite number, got {value}", field=name)
    return value


def s_curves(
    distance_mm: ArrayLike, v_max_mm_s: float, a_max_mm_s2: float, j_max_mm_s3: float
) -> list[SCurve]:
    """Time-optimal jerk-limited profiles, one per distance of ``distance_mm`` (K,), mm."""
    d = np.atleast_1d(np.asarray(distance_mm, dtype=np.float64))
    if d.ndim != 1 or not (np.isfinite(d).all() and (d > 0).all()):
        raise InputError("must be positive finite distances, shape (K,)", field="distance_mm")
    v = _positive(v_max_mm_s, "v_max_mm_s")
    a = _positive(a_max_mm_s2, "a_max_mm_s2")
    j = _positive(j_max_mm_s3, "j_max_mm_s3")
    tj, ta, tv = s_curve_params(d, v, a, j)
    return [
        SCurve(float(di), j, float(tji), float(tai), float(tvi))
        for di, tji, tai, tvi in zip(d.tolist(), tj.tolist(), ta.tolist(), tv.tolist(), strict=True)
    ]


def s_curve(
    distance_mm: float, v_max_mm_s: float, a_max_mm_s2: float, j_max_mm_s3: float
) -> SCurve:
    """The time-optimal rest-to-rest profile for |v| <= v_max, |a| <= a_max, |jerk| <= j_max."""
    return s_curves([distance_mm], v_max_mm_s, a_max_mm_s2, j_max_mm_s3)[0]


def build_s_curve(
    spec: ProfileSpec, robot: RobotConfig, starts_mm: Array, ends_mm: Array
) -> list[Profile]:
    """The planner's builder for kind 's_curve': starts_mm, ends_mm (K, 2) -> K profiles."""
    delta = np.asarray(ends_mm, dtype=np.float64) - np.asarray(starts_mm, dtype=np.float64)
    distance = np.hypot(delta[:, 0], delta[:, 1])
    if distance.size == 0:
        return []
    v, a, j = spec.v_max_mm_s, spec.a_max_mm_s2, spec.j_max_mm_s3
    if v is None or a is None or j is None:  # ProfileSpec refuses this; a clear word if not
        raise InputError("needs v_max_mm_s, a_max_mm_s2 and j_max_mm_s3", field="profile")
    return list(s_curves(distance, v, a, j))
