"""The simulated platform's sway: a point mass on the elastic cables, behind the winches.

The winches put the platform's rigid pose r(t) (where cable lengths L2, L3 would hold it
if the cables did not stretch: the planner's setpoints are the lengths under the nominal
tension). The true pose is p = r + e, with the sway e obeying the linearized model of
``cdpr_core.sway``:

    m e'' + C e' + K e = -m r''

K the stiffness at the rigid pose (held over pieces of 10 ms, from each piece's middle
pose), C modal damping at the robot's
``sway_damping_ratio``. Discretization: exact for a zero-order-hold input, per cycle,
in the modal coordinates of K: with lambda = -zeta w + i w_d and z = q' - conj(lambda) q,

    z_k = mu z_(k-1) + (mu - 1) / lambda f_k,   mu = exp(lambda Ts),

f_k = -phiᵀ r''_k with r''_k the second difference of the rigid poses ending at cycle k
(so the sway lags the winches by about a cycle, as a mass behind a spring does). The
recursion over a piece is one cumulative sum (in blocks short enough that mu^-k stays
finite for very stiff ropes), not a loop over cycles. With EA very large the modes are far
above the control rate and e is a quasi-static r'' / w^2, nanometres: the rigid drive.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from cdpr_core import RobotConfig
from cdpr_core.sway import modes

Array = NDArray[np.float64]
# K is held over pieces of 10 ms (a thirtieth of a 3 Hz period), taken at each piece's
# middle pose: the stiffness changes along the path.
PIECE_S = 0.01
_MAX_LOG_GROWTH = 300.0  # |mu|^-k up to e^300 (1e130) within a block: far from overflow


@dataclass(frozen=True)
class SwayChunk:
    """One chunk's sway before deciding how many cycles stand: e and e' per cycle (k, 2)."""

    offset_mm: Array
    speed_mm_s: Array
    rigid_mm: Array


class PlatformSway:
    """The sway state (e, e') and the last two rigid poses the winches gave."""

    def __init__(self, robot: RobotConfig, rate_hz: float, position_mm: Array) -> None:
        self.robot = robot
        self.rate_hz = float(rate_hz)
        self.offset_mm = np.zeros(2)
        self.speed_mm_s = np.zeros(2)
        self._rigid_hist = np.repeat(np.asarray(position_mm, dtype=np.float64)[None, :], 2, 0)

    def place(self, position_mm: Array) -> None:
        """At rest at ``position_mm`` (homing, placing): no sway."""
        self.offset_mm = np.zeros(2)
        self.speed_mm_s = np.zeros(2)
        self._rigid_hist = np.repeat(np.asarray(position_mm, dtype=np.float64)[None, :], 2, 0)

    def nudge(self, offset_mm: Array, speed_mm_s: Array) -> None:
        """Push the platform off its equilibrium (a hand, a gust): adds to e and e'."""
        self.offset_mm = self.offset_mm + np.asarray(offset_mm, dtype=np.float64)
        self.speed_mm_s = self.speed_mm_s + np.asarray(speed_mm_s, dtype=np.float64)

    def respond(self, rigid_mm: Array, rigid: bool = False) -> SwayChunk:
        """The sway over the k cycles whose rigid poses are ``rigid_mm`` (k, 2); none at all
        (the rigid platform) when ``rigid``."""
        k = rigid_mm.shape[0]
        if rigid:
            return SwayChunk(np.zeros((k, 2)), np.zeros((k, 2)), rigid_mm)
        hist = np.vstack([self._rigid_hist, rigid_mm])
        accel = (hist[2:] - 2 * hist[1:-1] + hist[:-2]) * self.rate_hz**2  # (k, 2) mm/s^2
        piece = max(1, round(PIECE_S * self.rate_hz))
        edges = list(range(0, k, piece)) + [k]
        middles = [(a + b - 1) // 2 for a, b in zip(edges[:-1], edges[1:], strict=True)]
        m = modes(self.robot, rigid_mm[middles])  # K of each piece, all at once
        offset, speed = np.empty((k, 2)), np.empty((k, 2))
        e, ed = self.offset_mm, self.speed_mm_s
        for i, (a, b) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
            if not np.isfinite(m.omega_rad_s[i]).all():  # no restoring stiffness: no model
                offset[a:b], speed[a:b] = e, 0.0
                continue
            offset[a:b], speed[a:b] = _modal_response(
                m.shapes[i], m.poles[i], m.damped_omega_rad_s[i], e, ed, accel[a:b], self.rate_hz
            )
            e, ed = offset[b - 1], speed[b - 1]
        return SwayChunk(offset, speed, rigid_mm)

    def commit(self, chunk: SwayChunk, n: int) -> None:
        """Keep the first ``n`` cycles of ``chunk``."""
        self.offset_mm = chunk.offset_mm[n - 1].copy()
        self.speed_mm_s = chunk.speed_mm_s[n - 1].copy()
        self._rigid_hist = np.vstack([self._rigid_hist, chunk.rigid_mm[:n]])[-2:]


def _modal_response(
    shapes: Array,
    poles: NDArray[np.complex128],
    damped_omega_rad_s: Array,
    offset_mm: Array,
    speed_mm_s: Array,
    accel_mm_s2: Array,
    rate_hz: float,
) -> tuple[Array, Array]:
    """e and e' (k, 2) over k cycles of one stiffness, from (e, e') and the rigid accel."""
    ts = 1.0 / rate_hz
    lam, wd = poles, damped_omega_rad_s
    sigma = -lam.real
    q0, qd0 = shapes.T @ offset_mm, shapes.T @ speed_mm_s
    z = qd0 - np.conj(lam) * q0  # (2,) complex
    force = -(accel_mm_s2 @ shapes)  # (k, 2): modal force per cycle, mm/s^2
    beta = (np.exp(lam * ts) - 1) / lam
    k = accel_mm_s2.shape[0]
    out = np.empty((k, 2), dtype=np.complex128)
    block = int(max(1, min(k, _MAX_LOG_GROWTH / max(float(sigma.max()) * ts, 1e-300))))
    start = 0
    while start < k:  # one block for any real rope; a few for a near-rigid one
        stop = min(k, start + block)
        j = np.arange(1, stop - start + 1)[:, None]  # 1..n within the block
        growth = np.exp(lam[None, :] * ts * j)  # mu^j
        acc = z[None, :] + np.cumsum(beta * force[start:stop] / growth, axis=0)
        out[start:stop] = growth * acc
        z = out[stop - 1]
        start = stop
    q = out.imag / wd
    qd = out.real - sigma * q
    return q @ shapes.T, qd @ shapes.T
