"""Input shaping: a profile convolved with a few impulses so a mode is not left swaying.

For a mode (omega_n, zeta) with damped period T_d = 2 pi / (omega_n sqrt(1 - zeta^2)) and
K = exp(-zeta pi / sqrt(1 - zeta^2)) (Singer & Seering 1990):

- ZV:  amplitudes 1 / (1 + K), K / (1 + K) at 0 and T_d / 2;
- ZVD: amplitudes 1, 2 K, K^2 over (1 + K)^2 at 0, T_d / 2 and T_d (more robust to a
  mistuned frequency, twice as long).

The shaped path s(t) = sum A_i s_base(t - t_i) covers the same distance (the amplitudes
add up to 1) and lasts t_last longer; its speed and acceleration are convex combinations
of the base's, so never larger. The planner tunes each segment's shaper to the lowest
mode at its stop pose (``cdpr_core.sway``) and checks the shaped samples like any other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_core.errors import InputError
from cdpr_core.profiles import Profile
from cdpr_core.robot import RobotConfig
from cdpr_core.sway import lowest_mode_problem, modes

Array = NDArray[np.float64]
SHAPERS = ("zv", "zvd")


def shaper_impulses(
    kind: str, omega_rad_s: float, damping_ratio: float
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(amplitudes, times_s) of a ZV or ZVD shaper for one mode."""
    if kind not in SHAPERS:
        raise InputError(f"unknown shaper '{kind}': use one of {', '.join(SHAPERS)}", "shaping")
    if not (math.isfinite(omega_rad_s) and omega_rad_s > 0):
        raise InputError(f"needs a positive mode frequency, got {omega_rad_s} rad/s", "shaping")
    root = math.sqrt(1 - damping_ratio**2)
    k = math.exp(-damping_ratio * math.pi / root)
    half_period_s = math.pi / (omega_rad_s * root)
    if kind == "zv":
        return (1 / (1 + k), k / (1 + k)), (0.0, half_period_s)
    norm = (1 + k) ** 2
    return (1 / norm, 2 * k / norm, k * k / norm), (0.0, half_period_s, 2 * half_period_s)


@dataclass(frozen=True)
class Shaped:
    """``base`` convolved with impulses (amplitudes add up to 1, times from 0 upwards)."""

    base: Profile
    amplitudes: tuple[float, ...]
    times_s: tuple[float, ...]

    @property
    def distance_mm(self) -> float:
        return self.base.distance_mm

    @property
    def duration_s(self) -> float:
        return self.base.duration_s + self.times_s[-1]

    def evaluate(self, t_s: ArrayLike) -> tuple[Array, Array, Array]:
        t = np.asarray(t_s, dtype=np.float64)
        s, v, a = (np.zeros(t.shape) for _ in range(3))
        end = self.base.duration_s
        for amplitude, delay in zip(self.amplitudes, self.times_s, strict=True):
            local = t - delay
            bs, bv, ba = self.base.evaluate(local)
            moving = (local >= 0) & (local <= end)  # at rest outside, whatever the base does
            s += amplitude * np.where(local < 0, 0.0, np.where(local > end, self.distance_mm, bs))
            v += amplitude * np.where(moving, bv, 0.0)
            a += amplitude * np.where(moving, ba, 0.0)
        return s, v, a


def shape_segments(
    shapes: list[Profile], robot: RobotConfig, stops_mm: Array, kind: str
) -> list[Profile]:
    """Each segment's profile shaped for the lowest mode at its stop, stops_mm (K, 2).

    A stop with no usable mode (near-singular stiffness) is refused in words, naming it.
    """
    problems = lowest_mode_problem(robot, stops_mm)
    for index, problem in enumerate(problems):
        if problem:
            raise InputError(
                f"'{kind}' shaping for the stop of segment {index}: {problem}", "profile.shaping"
            )
    omega = modes(robot, stops_mm).omega_rad_s[:, 0]
    out: list[Profile] = []
    for shape, w in zip(shapes, omega.tolist(), strict=True):
        amplitudes, times = shaper_impulses(kind, w, robot.sway_damping_ratio)
        out.append(Shaped(shape, amplitudes, times))
    return out
