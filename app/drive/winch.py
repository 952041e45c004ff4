"""The two winch axes in cyclic synchronous position mode, as a servo drive moves them.

Each axis (cable L2 or L3, length L in mm, speed v in mm/s) follows its setpoint r with a
position loop, velocity feed-forward and a first-order velocity loop:

    dL/dt = v,    dv/dt = (v_cmd - v) / tau,    v_cmd = k_ff dr/dt + k_p (r - L)

discretized exactly (zero-order hold per control cycle), so it is stable at any rate. With
k_ff < 1 the cable lags the setpoint by (1 - k_ff) v / k_p at constant speed (0.5 mm at
200 mm/s with the defaults). On top come the winch's limits: cable speed, cable
acceleration, and the acceleration the motor torque leaves after holding the tension
(torque = T r + J alpha at the drum).

While no limit binds the response is linear, and a whole chunk of cycles is one matrix
product; a chunk in which a limit binds is recomputed cycle by cycle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from cdpr_core import RobotConfig

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ServoTuning:
    """Position-loop gain, velocity-loop time constant, feed-forward, drum inertia."""

    position_gain_1_s: float = 40.0
    velocity_lag_s: float = 0.005
    feed_forward: float = 0.9
    drum_inertia_kg_m2: float = 5e-4


def _expm(m: Array) -> Array:
    """Matrix exponential by scaling and squaring a Taylor series (small matrices only)."""
    norm = float(np.abs(m).sum(axis=1).max())
    squarings = max(0, int(np.ceil(np.log2(norm))) + 1) if norm > 0.5 else 0
    a = m / 2.0**squarings
    term = np.eye(m.shape[0])
    out = term.copy()
    for k in range(1, 18):
        term = term @ a / k
        out = out + term
    for _ in range(squarings):
        out = out @ out
    return out


@dataclass(frozen=True)
class ChunkResponse:
    """Cable length and speed after each cycle of a chunk, shape (k, 2) each (L2, L3)."""

    length_mm: Array
    speed_mm_s: Array


class WinchPair:
    """Both driven axes; holds their state (length, speed) and steps it by chunks of cycles."""

    def __init__(
        self,
        robot: RobotConfig,
        control_rate_hz: float,
        length_mm: Array,
        tuning: ServoTuning = ServoTuning(),  # noqa: B008 (frozen, shared safely)
        max_chunk: int = 200,
    ) -> None:
        self.robot = robot
        self.tuning = tuning
        self.length_mm = np.array(length_mm, dtype=np.float64)
        self.speed_mm_s = np.zeros(2)
        self.last_setpoint_mm = self.length_mm.copy()
        self.max_chunk = max_chunk
        self.set_rate(control_rate_hz)

    def set_rate(self, control_rate_hz: float) -> None:
        """Discretize for a new control period and precompute the chunk response matrices."""
        ts = 1.0 / control_rate_hz
        self.ts_s = ts
        kp, tau = self.tuning.position_gain_1_s, self.tuning.velocity_lag_s
        cont = np.zeros((3, 3))
        cont[0, 1] = 1.0
        cont[1, 0] = -kp / tau
        cont[1, 1] = -1.0 / tau
        cont[1, 2] = 1.0 / tau
        disc = _expm(cont * ts)
        a, b = disc[:2, :2], disc[:2, 2]
        self._a, self._b = a, b
        n = self.max_chunk
        powers = np.empty((n + 1, 2, 2))
        powers[0] = np.eye(2)
        for j in range(1, n + 1):
            powers[j] = powers[j - 1] @ a
        self._free = powers[1:]  # row j: A^(j+1), the response to the initial state
        impulse = powers[:n] @ b  # (n, 2): A^j B
        lag = np.arange(n)[:, None] - np.arange(n)[None, :]
        mask = lag >= 0
        self._forced_l = np.where(mask, impulse[np.clip(lag, 0, None), 0], 0.0)
        self._forced_v = np.where(mask, impulse[np.clip(lag, 0, None), 1], 0.0)

    def hold_brake(self) -> None:
        """The brakes hold the drums: no motion, and the setpoint follows the actual length."""
        self.speed_mm_s[:] = 0.0
        self.last_setpoint_mm = self.length_mm.copy()

    def place(self, length_mm: Array) -> None:
        """Set the lengths (homing); at rest."""
        self.length_mm = np.array(length_mm, dtype=np.float64)
        self.speed_mm_s[:] = 0.0
        self.last_setpoint_mm = self.length_mm.copy()

    def accel_limits_mm_s2(self, tension_n: Array) -> Array:
        """Per axis: the cable acceleration limit, lowered by what the tension leaves of the
        motor torque (zero when the tension alone needs the full torque)."""
        r_m = self.robot.drum_radius_mm / 1000.0
        spare_n_m = self.robot.winch_torque_max_n_m - np.abs(tension_n) * r_m
        torque_limited = np.maximum(spare_n_m, 0.0) / self.tuning.drum_inertia_kg_m2 * r_m * 1000
        limit: Array = np.minimum(self.robot.cable_accel_max_mm_s2, torque_limited)
        return limit

    def respond(
        self, setpoint_mm: Array, accel_limit_mm_s2: Array, speed_limit_mm_s: Array
    ) -> ChunkResponse:
        """Lengths and speeds after each of the k cycles of ``setpoint_mm`` (k, 2); the state
        is not changed (``commit`` does that, possibly for fewer cycles)."""
        k = setpoint_mm.shape[0]
        ts, tuning = self.ts_s, self.tuning
        previous = np.vstack([self.last_setpoint_mm[None, :], setpoint_mm[:-1]])
        drive = tuning.feed_forward * (setpoint_mm - previous) / ts
        drive += tuning.position_gain_1_s * setpoint_mm
        state = np.vstack([self.length_mm, self.speed_mm_s])  # (2 states, 2 axes)
        free = self._free[:k] @ state  # (k, 2 states, 2 axes)
        length = free[:, 0, :] + self._forced_l[:k, :k] @ drive
        speed = free[:, 1, :] + self._forced_v[:k, :k] @ drive
        accel = np.diff(np.vstack([self.speed_mm_s, speed]), axis=0) / ts
        slack = 1e-9
        if (np.abs(speed) <= speed_limit_mm_s + slack).all() and (
            np.abs(accel) <= accel_limit_mm_s2 + slack
        ).all():
            return ChunkResponse(length, speed)
        return self._respond_limited(drive, accel_limit_mm_s2, speed_limit_mm_s)

    def _respond_limited(
        self, drive: Array, accel_limit: Array, speed_limit: Array
    ) -> ChunkResponse:
        """The same model cycle by cycle, with the speed and acceleration clipped."""
        a, b, ts = self._a, self._b, self.ts_s
        a00, a01, a10, a11 = float(a[0, 0]), float(a[0, 1]), float(a[1, 0]), float(a[1, 1])
        b0, b1 = float(b[0]), float(b[1])
        k = drive.shape[0]
        length = np.empty((k, 2))
        speed = np.empty((k, 2))
        for axis in (0, 1):
            pos, vel = float(self.length_mm[axis]), float(self.speed_mm_s[axis])
            dv_max = float(accel_limit[axis]) * ts
            v_max = float(speed_limit[axis])
            column = drive[:, axis].tolist()
            for j in range(k):  # only chunks in which a limit binds come here
                w = column[j]
                new_pos = a00 * pos + a01 * vel + b0 * w
                new_vel = a10 * pos + a11 * vel + b1 * w
                clipped = min(max(new_vel, vel - dv_max), vel + dv_max)
                clipped = min(max(clipped, -v_max), v_max)
                if clipped != new_vel:
                    new_pos = pos + 0.5 * (vel + clipped) * ts
                pos, vel = new_pos, clipped
                length[j, axis] = pos
                speed[j, axis] = vel
        return ChunkResponse(length, speed)

    def commit(self, response: ChunkResponse, setpoint_mm: Array, cycles: int) -> None:
        """Advance the state by the first ``cycles`` cycles of a response."""
        if cycles <= 0:
            return
        self.length_mm = response.length_mm[cycles - 1].copy()
        self.speed_mm_s = response.speed_mm_s[cycles - 1].copy()
        self.last_setpoint_mm = setpoint_mm[cycles - 1].copy()
