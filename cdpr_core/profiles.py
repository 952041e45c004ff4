"""Rest-to-rest speed profiles along a straight segment.

A profile is shaped like a ruckig trajectory: it has ``duration_s`` and a
vectorized ``evaluate(t_s)`` returning path position s (mm), speed ds/dt
(mm/s) and acceleration d2s/dt2 (mm/s^2) at every time of the array.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_core.errors import InputError

Array = NDArray[np.float64]


class Profile(Protocol):
    """What the planner needs of a speed profile."""

    @property
    def distance_mm(self) -> float: ...

    @property
    def duration_s(self) -> float: ...

    def evaluate(self, t_s: ArrayLike) -> tuple[Array, Array, Array]: ...


def trapezoid_phase_samples(
    t_s: Array,
    accel_time_s: Array | float,
    decel_start_s: Array | float,
    cruise_mm_s: Array | float,
    accel_mm_s2: Array | float,
) -> tuple[Array, Array, Array]:
    """The trapezoid of the paper's equation 13 for 0 <= t <= T, elementwise and branch-free.

    With r = min(t, t_a) the time spent accelerating and f = max(t - (T - t_a), 0)
    the time spent decelerating: s = a (r - f)(r + f) / 2 + v (t - r),
    ds/dt = a (r - f). A zero-length "profile" (all parameters 0) holds at 0.
    """
    r = np.minimum(t_s, accel_time_s)
    f = np.maximum(t_s - decel_start_s, 0.0)
    r_minus_f = r - f
    speed = accel_mm_s2 * r_minus_f
    s = 0.5 * speed * (r + f)
    s += cruise_mm_s * (t_s - r)
    rising = t_s <= accel_time_s
    accel = accel_mm_s2 * (rising.astype(np.float64) - (t_s > decel_start_s))
    return s, speed, accel


def trapezoid_samples(
    t_s: Array,
    distance_mm: Array | float,
    cruise_mm_s: Array | float,
    accel_mm_s2: Array | float,
    duration_s: Array | float,
) -> tuple[Array, Array, Array]:
    """s, ds/dt, d2s/dt2 of a trapezoid at times t_s; at rest outside [0, T].

    Every argument is an array of one shape (or broadcastable).
    """
    t_a = np.divide(cruise_mm_s, accel_mm_s2)
    t = np.clip(t_s, 0.0, duration_s)
    s, v, a = trapezoid_phase_samples(
        t, t_a, np.subtract(duration_s, t_a), cruise_mm_s, accel_mm_s2
    )
    end = t_s >= duration_s
    s = np.where(end, distance_mm, s)  # exactly D, and exactly at rest, at and after the end
    v = np.where(end, 0.0, v)
    a = np.where((t_s < 0) | (t_s > duration_s), 0.0, a)
    return s, v, a


@dataclass(frozen=True)
class Trapezoid:
    """A symmetric trapezoid (or triangle) covering ``distance_mm``.

    It accelerates at ``accel_mm_s2`` to ``cruise_mm_s``, cruises, and
    decelerates to rest; duration = D / v + v / a. A triangle is the case
    v = sqrt(a D), where the cruise phase has zero length.
    """

    distance_mm: float
    cruise_mm_s: float
    accel_mm_s2: float

    @property
    def accel_time_s(self) -> float:
        return self.cruise_mm_s / self.accel_mm_s2

    @property
    def duration_s(self) -> float:
        return self.distance_mm / self.cruise_mm_s + self.cruise_mm_s / self.accel_mm_s2

    def evaluate(self, t_s: ArrayLike) -> tuple[Array, Array, Array]:
        t = np.asarray(t_s, dtype=np.float64)
        return trapezoid_samples(
            t,
            self.distance_mm,
            self.cruise_mm_s,
            self.accel_mm_s2,
            self.duration_s,
        )

    def stretched(self, duration_s: float) -> Trapezoid:
        """The same shape slowed to last ``duration_s`` (>= its own): v and a only go down."""
        k = self.duration_s / duration_s
        if k > 1 + 1e-12:
            raise InputError(
                f"cannot shorten a {self.duration_s} s profile to {duration_s} s", "duration_s"
            )
        return Trapezoid(self.distance_mm, self.cruise_mm_s * k, self.accel_mm_s2 * k * k)


@dataclass(frozen=True)
class TimeScaled:
    """Any profile slowed to last ``duration_s`` (>= its own): s'(t) = s(k t), k <= 1.

    Speeds scale by k and accelerations by k^2, so limits that held still hold.
    """

    base: Profile
    duration_s: float

    @property
    def distance_mm(self) -> float:
        return self.base.distance_mm

    def evaluate(self, t_s: ArrayLike) -> tuple[Array, Array, Array]:
        k = self.base.duration_s / self.duration_s
        s, v, a = self.base.evaluate(np.asarray(t_s, dtype=np.float64) * k)
        return s, v * k, a * (k * k)


def _positive(value: float, name: str) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise InputError(f"must be a positive finite number, got {value}", field=name)
    return value


def trapezoid_params(
    distance_mm: Array, v_max_mm_s: Array | float, a_max_mm_s2: Array | float
) -> tuple[Array, Array]:
    """Cruise speed and acceleration of time-optimal trapezoids, elementwise."""
    accel = np.broadcast_to(np.asarray(a_max_mm_s2, dtype=np.float64), distance_mm.shape)
    return np.minimum(v_max_mm_s, np.sqrt(accel * distance_mm)), accel


def equal_thirds_params(distance_mm: Array, v_max_mm_s: Array | float) -> tuple[Array, Array]:
    """Cruise speed and acceleration of the paper's equal-thirds profiles, elementwise."""
    cruise = np.broadcast_to(np.asarray(v_max_mm_s, dtype=np.float64), distance_mm.shape)
    return cruise, 2 * cruise**2 / distance_mm


def trapezoid(distance_mm: float, v_max_mm_s: float, a_max_mm_s2: float) -> Trapezoid:
    """Time-optimal rest-to-rest profile for |v| <= v_max, |a| <= a_max.

    Full trapezoid when D >= v_max^2 / a_max, else a triangle peaking at sqrt(a_max D).
    """
    d = _positive(distance_mm, "distance_mm")
    v = _positive(v_max_mm_s, "v_max_mm_s")
    a = _positive(a_max_mm_s2, "a_max_mm_s2")
    cruise, accel = trapezoid_params(np.array(d), v, a)
    return Trapezoid(d, float(cruise), float(accel))


def equal_thirds(distance_mm: float, v_max_mm_s: float) -> Trapezoid:
    """The paper's profile: acceleration, cruise and deceleration each last T / 3.

    T = 3 D / (2 v_max) and the acceleration is 2 v_max^2 / D (which the
    planner checks against a_max).
    """
    d = _positive(distance_mm, "distance_mm")
    v = _positive(v_max_mm_s, "v_max_mm_s")
    cruise, accel = equal_thirds_params(np.array(d), v)
    return Trapezoid(d, float(cruise), float(accel))
