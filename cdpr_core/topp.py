"""Time-optimal rest-to-rest motion along straight segments, by phase-plane reachability.

On a segment p(s) = B1 + s n (s in mm along the unit direction n) every limit
of the robot is linear in the path acceleration u = s'' (mm/s^2) and the
squared path speed x = s'^2 (mm^2/s^2). With L' = dL/ds = (p - P) . n / L and
L'' = d2L/ds2 = (1 - L'^2) / L for each cable:

- winch speed      |L'| sqrt(x) <= cable_speed_max           (L2, L3)
- sensor speed     |L'| sqrt(x) <= sensor_speed_max          (L1, L4)
- winch accel      |L' u + L'' x| <= cable_accel_max         (L2, L3)
- tensions         t_min <= e_j + c_j u <= t_max             (T2, T3)
- platform         x <= v_max^2, |u| <= a_max                (optional)

with e_j the static tension and c_j its change per mm/s^2 of path acceleration
(statics: T2 u2 + T3 u3 = m (a + g y_hat) - F_p (u1 + u4)).

Method: reachability analysis (TOPP-RA, Pham & Pham 2018) with first-order
interpolation. On N + 1 stations s_0 = 0 < ... < s_N = D, denser near both
ends where the platform is slow, u is constant on each interval, so
x_{k+1} = x_k + 2 (s_{k+1} - s_k) u_k, and the interval's u meets the limits at
both of its stations. A backward pass gives the largest speed K_k from which
the segment can still stop at its end; a forward pass takes the largest
admissible u that keeps x_{k+1} <= K_{k+1}. The two passes loop over stations,
vectorized over all segments of a mission at once; every constraint is built
and checked vectorized. The duration is within about 0.03 % of the optimum on
the paper's mission with the default 100 intervals (the error is first order
in the station spacing).

Between stations the limits hold to O(spacing^2) only, so the result is
verified on sub-samples of every interval with the planner's own kinematics
and statics, and each segment is slowed by a uniform time scaling (speeds by
k, accelerations by k^2) just enough to keep every limit ``SAFETY`` (relative)
inside its bound. What remains between sub-samples is of order 1e-8 relative,
well inside the 1e-6 relative tolerance of the planner's checks.

Slowing down and tensions: slowed by k, T_j = e_j + k^2 c_j u lies between the
static tension e_j and the original one, so where e_j is in range the planner's
stretch to whole control cycles keeps T_j in range. Where it is not (the
segment crosses a pose the platform cannot hold still in, passing only thanks
to its acceleration) the solver also holds T_j in range at k^2 = kappa, the most
that stretch can slow a segment (one cycle at the lowest rate a mission
allows, 10 Hz). A segment that no motion can make feasible (for example one
that starts or ends where the platform cannot rest) is planned within the
cable speed and acceleration limits only, says so, and the planner's checks
name the limit it breaks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_core.errors import InputError
from cdpr_core.kinematics import as_points, cable_state
from cdpr_core.robot import RobotConfig
from cdpr_core.statics import tensions_from_geometry

if TYPE_CHECKING:
    from cdpr_core.mission import ProfileSpec
    from cdpr_core.profiles import Profile

Array = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

DEFAULT_STATIONS = 100
SAFETY = 2e-6  # relative margin kept inside every limit after verification
_CLUSTER = 0.8  # station density 1 - 0.8 cos(2 pi s / D): 9 times denser at the ends
_SUBSAMPLES = 4  # verification points per interval: its first station and three inside
_BIG = 1e30  # "no bound"; finite so that 0 * bound stays 0
_TINY = 1e-12  # a smaller coefficient of u counts as this, keeping its sign
_LONGEST_CYCLE_S = 0.1  # one control cycle at the lowest rate a mission allows (10 Hz)

# The limits, in the order of the utilization columns.
LIMIT_NAMES = (
    "L1 sensor speed",
    "L2 speed",
    "L3 speed",
    "L4 sensor speed",
    "L2 acceleration",
    "L3 acceleration",
    "T2 minimum tension",
    "T2 maximum tension",
    "T3 minimum tension",
    "T3 maximum tension",
    "platform speed v_max",
    "platform acceleration a_max",
)


@dataclass(frozen=True)
class LimitSpan:
    """One stretch of a segment where one limit binds, in the profile's own time."""

    limit: str
    t_start_s: float
    t_end_s: float

    def describe(self, scale: float = 1.0) -> str:
        return (
            f"limited by {self.limit} from {self.t_start_s * scale:.2f} "
            f"to {self.t_end_s * scale:.2f} s"
        )


@dataclass(frozen=True, eq=False)
class TimeOptimalProfile:
    """A rest-to-rest profile with constant path acceleration between stations.

    station_s_mm, station_t_s, station_speed_mm_s: shape (N + 1,), position
    along the segment, time and speed at the stations; interval_accel_mm_s2,
    shape (N,), the path acceleration between them. ``spans`` says which limit
    binds when. ``feasible`` is False when no motion meets every limit; the
    profile then meets the cable speed and acceleration limits only and
    ``note`` says why.
    """

    distance_mm: float
    station_s_mm: Array
    station_t_s: Array
    station_speed_mm_s: Array
    interval_accel_mm_s2: Array
    spans: tuple[LimitSpan, ...]
    feasible: bool = True
    note: str = ""

    @property
    def duration_s(self) -> float:
        return float(self.station_t_s[-1])

    @property
    def limited_by(self) -> tuple[str, ...]:
        """Which limit binds when, e.g. 'limited by L3 acceleration from 0.00 to 1.20 s'."""
        return self.limited_by_for(self.duration_s)

    def limited_by_for(self, duration_s: float) -> tuple[str, ...]:
        """``limited_by`` with the times of this profile slowed to last ``duration_s``."""
        scale = duration_s / self.duration_s
        words = tuple(span.describe(scale) for span in self.spans)
        return (self.note, *words) if self.note else words

    def evaluate(self, t_s: ArrayLike) -> tuple[Array, Array, Array]:
        """s (mm), ds/dt (mm/s), d2s/dt2 (mm/s^2) at times t_s (any shape); at rest outside."""
        t = np.asarray(t_s, dtype=np.float64)
        tc = np.clip(t, 0.0, self.duration_s)
        last = self.interval_accel_mm_s2.size - 1
        k = np.clip(np.searchsorted(self.station_t_s, tc, side="right") - 1, 0, last)
        tau = tc - self.station_t_s[k]
        u = self.interval_accel_mm_s2[k]
        v0 = self.station_speed_mm_s[k]
        s = np.minimum(self.station_s_mm[k] + tau * (v0 + 0.5 * u * tau), self.distance_mm)
        v = np.maximum(v0 + u * tau, 0.0)
        # Right-continuous, like the motion: from T on (to rounding) the platform is at rest
        # on the end point, so a plan's last sample is checked in the pose it holds.
        done = tc >= self.duration_s * (1 - 1e-12)
        s = np.where(done, self.distance_mm, s)
        v = np.where(done, 0.0, v)
        a = np.where(done | (t < 0), 0.0, u)
        return s, v, a


@dataclass(frozen=True)
class _Limits:
    cable_speed_mm_s: float
    cable_accel_mm_s2: float
    sensor_speed_mm_s: float
    tension_min_n: float
    tension_max_n: float
    v_max_mm_s: float  # inf: no Cartesian limit
    a_max_mm_s2: float

    @classmethod
    def of(cls, robot: RobotConfig, v_max_mm_s: float | None, a_max_mm_s2: float | None) -> _Limits:
        return cls(
            robot.cable_speed_max_mm_s,
            robot.planned_cable_accel_max_mm_s2,
            robot.sensor_speed_max_mm_s,
            robot.tension_min_n,
            robot.tension_max_n,
            math.inf if v_max_mm_s is None else _positive(v_max_mm_s, "v_max_mm_s"),
            math.inf if a_max_mm_s2 is None else _positive(a_max_mm_s2, "a_max_mm_s2"),
        )


def _positive(value: float, name: str) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise InputError(f"must be a positive finite number, got {value}", field=name)
    return value


def station_fractions(stations: int) -> Array:
    """Station positions as fractions of the segment, shape (stations + 1,), denser at the ends."""
    xi = np.linspace(0.0, 1.0, stations + 1)
    return xi - _CLUSTER * np.sin(2 * np.pi * xi) / (2 * np.pi)


@dataclass(frozen=True)
class _Path:
    """K straight segments: start_mm, direction (K, 2); distance_mm (K,)."""

    start_mm: Array
    direction: Array
    distance_mm: Array

    def state(
        self, robot: RobotConfig, s_mm: Array, v_mm_s: Array, a_mm_s2: Array
    ) -> tuple[Array, Array, Array, Array, Array]:
        """Cable lengths, speeds, accelerations (4, ...); tensions T2, T3 and at rest (2, ...).

        s_mm, v_mm_s, a_mm_s2: path position, speed, acceleration, shape (K, ...).
        Computed with the planner's own cable_state and tensions_from_geometry.
        """
        shape = s_mm.shape
        extra = (1,) * (s_mm.ndim - 1)
        nx = np.broadcast_to(self.direction[:, 0].reshape(-1, *extra), shape).ravel()
        ny = np.broadcast_to(self.direction[:, 1].reshape(-1, *extra), shape).ravel()
        s, v, a = s_mm.ravel(), v_mm_s.ravel(), a_mm_s2.ravel()
        x = np.broadcast_to(self.start_mm[:, 0].reshape(-1, *extra), shape).ravel() + s * nx
        y = np.broadcast_to(self.start_mm[:, 1].reshape(-1, *extra), shape).ravel() + s * ny
        acc = np.stack([a * nx, a * ny])
        with np.errstate(divide="ignore", invalid="ignore"):
            length, speed, accel, ux, uy = cable_state(robot, x, y, np.stack([v * nx, v * ny]), acc)
            tension = tensions_from_geometry(robot, ux, uy, acc)
            static = tensions_from_geometry(robot, ux, uy, np.zeros_like(acc))
        return (
            length.reshape(4, *shape),
            speed.reshape(4, *shape),
            accel.reshape(4, *shape),
            tension.reshape(2, *shape),
            static.reshape(2, *shape),
        )


@dataclass(frozen=True)
class _Stations:
    """Per-station coefficients of K segments with N + 1 stations each, shape (K, N+1)."""

    s_mm: Array
    dl_ds: Array  # (4, K, N+1): L'
    d2l_ds2: Array  # (4, K, N+1): L''
    static_n: Array  # (2, K, N+1): e, T2 and T3 at rest
    per_accel_n: Array  # (2, K, N+1): c, dT/du per mm/s^2 of path acceleration
    through_anchor: BoolArray  # (K,): the segment touches an anchor, no cable direction there


def _stations(robot: RobotConfig, path: _Path, stations: int) -> _Stations:
    s = path.distance_mm[:, None] * station_fractions(stations)[None, :]
    # At unit path speed the cable speed is L'; with 1 m/s^2 of path acceleration T - e
    # is 1000 c (T is linear in u, and the large step keeps rounding small).
    length, dl, _, pushed, static = path.state(robot, s, np.ones_like(s), np.full_like(s, 1e3))
    with np.errstate(divide="ignore", invalid="ignore"):
        d2l = (1.0 - dl * dl) / length
        per_accel = (pushed - static) / 1000.0
    bad = ~(np.isfinite(static) & np.isfinite(per_accel))  # on the top edge: no tensions
    static = np.where(bad, _BIG, static)
    per_accel = np.where(bad, 0.0, per_accel)
    # On an anchor a cable has no direction: leave it unlimited there, and say so.
    undefined = ~(np.isfinite(dl) & np.isfinite(d2l))
    through_anchor: BoolArray = np.asarray(undefined.any(axis=(0, 2)))
    dl, d2l = np.where(undefined, 0.0, dl), np.where(undefined, 0.0, d2l)
    return _Stations(s, dl, d2l, static, per_accel, through_anchor)


def _constraint_pairs(
    st: _Stations, lim: _Limits, kappa: float | None
) -> tuple[Array, Array, Array, Array]:
    """Two-sided limits lo <= a u + b x <= hi at every station: a, b, lo, hi, each (K, N+1, M)."""
    shape = st.s_mm.shape
    rows: list[tuple[Array, Array | float, Array | float, Array | float]] = []
    acc = lim.cable_accel_mm_s2
    rows += [(st.dl_ds[i], st.d2l_ds2[i], -acc, acc) for i in (1, 2)]
    if math.isfinite(lim.a_max_mm_s2):
        rows.append((np.ones(shape), 0.0, -lim.a_max_mm_s2, lim.a_max_mm_s2))
    tensions = math.isfinite(lim.tension_min_n) and math.isfinite(lim.tension_max_n)
    for e, c in zip(st.static_n, st.per_accel_n, strict=True) if tensions else ():
        lo, hi = lim.tension_min_n - e, lim.tension_max_n - e
        rows.append((c, 0.0, lo, hi))
        if kappa is not None:
            rows.append((kappa * c, 0.0, lo, hi))
    a, b, low, high = (
        np.stack([np.broadcast_to(row[i], shape) for row in rows], -1) for i in range(4)
    )
    return a, b, low, high


def _as_lines(a: Array, b: Array, lo: Array, hi: Array) -> tuple[Array, Array, Array]:
    """Bounds on u linear in x: W + Q x <= u <= U + Q x from lo <= a u + b x <= hi: U, W, Q."""
    a = np.where(np.abs(a) < _TINY, np.where(a < 0, -_TINY, _TINY), a)
    inv = 1.0 / a
    pos = a > 0
    return np.where(pos, hi, lo) * inv, np.where(pos, lo, hi) * inv, -b * inv


def _speed_cap(st: _Stations, lim: _Limits) -> Array:
    """Largest x = s'^2 that the speed limits allow at each station, (K, N+1)."""
    slope2 = np.maximum(st.dl_ds**2, 1.0 / _BIG)
    sensor, cable = lim.sensor_speed_mm_s**2, lim.cable_speed_mm_s**2
    cap = np.minimum(
        np.minimum(sensor / slope2[0], cable / slope2[1]),
        np.minimum(cable / slope2[2], sensor / slope2[3]),
    )
    out: Array = np.minimum(cap, min(lim.v_max_mm_s**2, _BIG))
    return out


def _overlap_cap(upper: Array, lower: Array, slope: Array) -> Array:
    """Largest x at which the u-bounds of one station (..., M) still overlap, (...)."""
    gap = upper[..., :, None] - lower[..., None, :]  # upper line i minus lower line j
    dq = slope[..., :, None] - slope[..., None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.where(dq < 0, gap / -dq, _BIG)
    cap: Array = bound.min(axis=(-2, -1))
    return cap


def _solve(st: _Stations, lim: _Limits, kappa: float | None) -> tuple[Array, BoolArray]:
    """Squared path speed x at every station (K, N+1), and which segments are feasible (K,)."""
    a, b, lo, hi = _constraint_pairs(st, lim, kappa)
    n_seg, n_int = a.shape[0], a.shape[1] - 1
    step2 = 2.0 * np.diff(st.s_mm, axis=1)[..., None]  # 2 (s_{k+1} - s_k), (K, N, 1)
    upper_st, lower_st, slope_st = _as_lines(a, b, lo, hi)
    cap = np.minimum(_speed_cap(st, lim), _overlap_cap(upper_st, lower_st, slope_st))
    cap = np.maximum(cap, 0.0)
    # Interval k in (u, x_k): station k as it is; station k+1 with x_{k+1} = x_k + 2 Delta u.
    upper_next, lower_next, slope_next = _as_lines(
        a[:, 1:] + step2 * b[:, 1:], b[:, 1:], lo[:, 1:], hi[:, 1:]
    )
    upper = np.concatenate([upper_st[:, :-1], upper_next], -1)  # (K, N, 2M)
    lower = np.concatenate([lower_st[:, :-1], lower_next], -1)
    slope = np.concatenate([slope_st[:, :-1], slope_next], -1)
    no_gain = np.zeros_like(cap[:, :-1, None])

    # Backward: the hardest braking must still get below K_{k+1}:
    # x_k + 2 Delta (W_j + Q_j x_k) <= K_{k+1} for every lower line j, i.e.
    # x_k <= K_{k+1} inv_j - off_j; the speed cap is one more line (inv 0, off -cap).
    grow = 1.0 + step2 * slope
    ok = grow > 0
    inv = np.where(ok, 1.0 / np.where(ok, grow, 1.0), 0.0)
    off = np.where(ok, step2 * lower * inv, -_BIG)
    back_inv = np.concatenate([inv, no_gain], -1).transpose(1, 0, 2).copy()  # (N, K, J)
    back_off = np.concatenate([off, -cap[:, :-1, None]], -1).transpose(1, 0, 2).copy()
    reach = np.empty((n_int + 1, n_seg))
    reach[-1] = 0.0
    buf = np.empty(back_inv.shape[1:])
    lowest = np.minimum.reduce
    for k in range(n_int - 1, -1, -1):  # the nature of the method: station after station
        np.multiply(back_inv[k], reach[k + 1][:, None], out=buf)
        buf -= back_off[k]
        lowest(buf, axis=1, out=reach[k])

    # Forward: x_{k+1} = the least of x_k + 2 Delta (U_j + Q_j x_k) over upper lines j, and K_{k+1}.
    gain = np.concatenate([1.0 + step2 * slope, no_gain], -1).transpose(1, 0, 2).copy()
    add = np.concatenate([step2 * upper, reach[1:].T[..., None]], -1).transpose(1, 0, 2).copy()
    x_t = np.empty((n_int + 1, n_seg))
    x_t[0] = 0.0
    buf = np.empty(gain.shape[1:])
    for k in range(n_int):
        np.multiply(gain[k], x_t[k][:, None], out=buf)
        buf += add[k]
        lowest(buf, axis=1, out=x_t[k + 1])
    x = np.ascontiguousarray(x_t.T)
    x[:, -1] = 0.0

    # Feasible when every interval's u also meets its lower lines and the platform moves.
    u = np.diff(x, axis=1) / step2[..., 0]
    need = (lower + slope * x[:, :-1, None]).max(-1)
    feasible = (reach[0] >= 0) & (u >= need - 1e-6 * np.maximum(np.abs(u), 1.0)).all(axis=1)
    feasible &= (x[:, 1:-1] > 0).all(axis=1)
    return np.maximum(x, 0.0), feasible


@dataclass(frozen=True)
class _Motion:
    """A solved x on the stations as a motion: times, speeds (K, N+1), accelerations (K, N)."""

    t_s: Array
    speed_mm_s: Array
    accel_mm_s2: Array

    @classmethod
    def of(cls, st: _Stations, x: Array) -> _Motion:
        step = np.diff(st.s_mm, axis=1)
        speed = np.sqrt(x)
        with np.errstate(divide="ignore"):  # a platform that never moves takes forever
            dt = 2.0 * step / (speed[:, :-1] + speed[:, 1:])
        t = np.concatenate([np.zeros((x.shape[0], 1)), np.cumsum(dt, axis=1)], axis=1)
        return cls(t, speed, np.diff(x, axis=1) / (2.0 * step))


def _tension_ratio(tension: Array, static: Array, lim: _Limits) -> tuple[Array, Array]:
    """How far the tensions (2, ...) have moved from rest towards t_max and t_min (1: there).

    Slowed by k the change scales by k^2, so 1 / ratio bounds k^2. A tension that
    moves away from its range (possible only where rest is out of range) gets inf.
    """
    with np.errstate(divide="ignore", invalid="ignore"):  # inf on the top edge
        change = tension - static
        up = np.where(change > 0, change / (lim.tension_max_n - static), 0.0)
        down = np.where(change < 0, change / (lim.tension_min_n - static), 0.0)
    up = np.where((up >= 0) & np.isfinite(up), up, np.inf)
    down = np.where((down >= 0) & np.isfinite(down), down, np.inf)
    return up, down


def _binding_spans(names: NDArray[np.intp], t_edges: Array, min_run: int = 3) -> list[LimitSpan]:
    """Runs of the binding limit: names (N,) indices into LIMIT_NAMES, t_edges (N+1,)."""
    change = np.flatnonzero(np.diff(names)) + 1
    starts = np.concatenate([[0], change]).tolist()
    ends = np.concatenate([change, [names.size]]).tolist()
    merged: list[list[int]] = []
    for a, b in zip(starts, ends, strict=True):  # a loop over runs, a handful per segment
        name = int(names[a])
        # A run of fewer than ``min_run`` intervals is the switch between two limits:
        # join it to the run before, so the words describe phases, not chattering.
        if merged and (b - a < min_run or merged[-1][0] == name):
            merged[-1][2] = b
        else:
            merged.append([name, a, b])
    if len(merged) > 1 and merged[0][2] - merged[0][1] < min_run:
        merged[1][1] = 0
        del merged[0]
    return [LimitSpan(LIMIT_NAMES[n], float(t_edges[a]), float(t_edges[b])) for n, a, b in merged]


def _verify(
    robot: RobotConfig,
    path: _Path,
    st: _Stations,
    lim: _Limits,
    motion: _Motion,
    feasible: BoolArray,
) -> tuple[Array, NDArray[np.intp]]:
    """Slowing k^2 per segment (K,) that meets every limit, and the binding limit (K, N)."""
    tau = (motion.t_s[:, 1:] - motion.t_s[:, :-1])[..., None] * (
        np.arange(_SUBSAMPLES) / _SUBSAMPLES
    )
    tau = np.where(np.isfinite(tau), tau, 0.0)
    u = np.broadcast_to(motion.accel_mm_s2[..., None], tau.shape)
    v = motion.speed_mm_s[:, :-1, None] + u * tau
    s = st.s_mm[:, :-1, None] + tau * (motion.speed_mm_s[:, :-1, None] + 0.5 * u * tau)
    _, speed, accel, tension, static = path.state(robot, s, v, u)
    up, down = _tension_ratio(tension, static, lim)
    vc, vs, ac = lim.cable_speed_mm_s, lim.sensor_speed_mm_s, lim.cable_accel_mm_s2
    # Columns as LIMIT_NAMES; speed-like ones scale by k, the others by k^2.
    use = np.stack(
        [
            np.abs(speed[0]) / vs,
            np.abs(speed[1]) / vc,
            np.abs(speed[2]) / vc,
            np.abs(speed[3]) / vs,
            np.abs(accel[1]) / ac,
            np.abs(accel[2]) / ac,
            down[0],
            up[0],
            down[1],
            up[1],
            v / lim.v_max_mm_s,
            np.abs(u) / lim.a_max_mm_s2,
        ],
        -1,
    )  # (K, N, S, 12)
    use = np.where(np.isfinite(use) | (use == np.inf), use, 0.0)  # NaN only on an anchor
    speed_like = np.array([0, 1, 2, 3, 10])
    worst = use.max(axis=(1, 2))  # (K, 12)
    worst[:, speed_like] **= 2
    with np.errstate(divide="ignore"):
        q = 1.0 / worst.max(axis=1)
        # Segments beyond help (and any tension lost between stations) are slowed for the
        # cable limits only: the planner's checks report what is left.
        hopeless = ~feasible | ~(q > 0)
        worst[hopeless, 6:10] = 0.0
        q = np.minimum(1.0, 1.0 / worst.max(axis=1)) * (1.0 - SAFETY) ** 2
    # The binding limit of each interval: the most used one in its middle (of the
    # kinematic ones where the tensions were given up on).
    middle = np.where(np.isfinite(use[:, :, _SUBSAMPLES // 2]), use[:, :, _SUBSAMPLES // 2], 0)
    middle[hopeless, :, 6:10] = 0.0
    return q, np.argmax(middle, axis=-1)


def time_optimal_profiles(
    robot: RobotConfig,
    starts_mm: ArrayLike,
    ends_mm: ArrayLike,
    v_max_mm_s: float | None = None,
    a_max_mm_s2: float | None = None,
    stations: int = DEFAULT_STATIONS,
) -> list[TimeOptimalProfile]:
    """The fastest rest-to-rest motion along each straight segment, one profile per segment.

    starts_mm, ends_mm: shape (K, 2), mm, every segment of positive length.
    The winch, sensor and tension limits come from ``robot``; ``v_max_mm_s``
    and ``a_max_mm_s2`` add optional Cartesian limits on the platform.
    ``stations`` is the number of grid intervals per segment.
    """
    starts = as_points(starts_mm, "starts_mm")
    ends = as_points(ends_mm, "ends_mm")
    if starts.shape != ends.shape:
        raise InputError(f"must match starts_mm {starts.shape}, got {ends.shape}", "ends_mm")
    if stations < 2:
        raise InputError(f"must be at least 2, got {stations}", field="stations")
    lim = _Limits.of(robot, v_max_mm_s, a_max_mm_s2)
    delta = ends - starts
    distance = np.hypot(delta[:, 0], delta[:, 1])
    if not (distance > 0).all():
        raise InputError("every segment must have a positive length", field="ends_mm")
    if starts.shape[0] == 0:
        return []
    path = _Path(starts, delta / distance[:, None], distance)
    st = _stations(robot, path, stations)

    out_of_range = (st.static_n < lim.tension_min_n) | (st.static_n > lim.tension_max_n)
    # The platform can rest at both ends of the segment, (K,).
    rests: BoolArray = np.logical_not(out_of_range[:, :, [0, -1]].any(axis=(0, 2)))
    x, feasible = _solve(st, lim, None)
    if out_of_range[:, rests].any():
        # Some pose on the way cannot be held still: keep the tensions in range under the
        # slowest stretch the planner may apply too (see the module docstring).
        duration = _Motion.of(st, x).t_s[:, -1]
        shortest = float(np.min(duration[feasible & rests], initial=np.inf))
        if math.isfinite(shortest):
            x, feasible = _solve(st, lim, (shortest / (shortest + _LONGEST_CYCLE_S)) ** 2)
    feasible &= rests & ~st.through_anchor
    notes = ["" for _ in range(starts.shape[0])]
    if not feasible.all():
        kinematic = _Limits(
            lim.cable_speed_mm_s,
            lim.cable_accel_mm_s2,
            lim.sensor_speed_mm_s,
            -math.inf,
            math.inf,
            lim.v_max_mm_s,
            lim.a_max_mm_s2,
        )
        x = np.where(feasible[:, None], x, _solve(st, kinematic, None)[0])
        for i in np.flatnonzero(~feasible).tolist():
            if st.through_anchor[i]:
                why = "the segment passes through a cable anchor"
            elif not rests[i]:
                why = "the platform cannot rest at an end of this segment within the tension limits"
            else:
                why = "no motion along this segment keeps both tensions in range"
            notes[i] = f"infeasible: {why}; planned within the cable limits only"

    motion = _Motion.of(st, x)
    q, binding = _verify(robot, path, st, lim, motion, feasible)
    k = np.sqrt(q)
    profiles = []
    for i in range(starts.shape[0]):  # one object per segment; everything inside is vectorized
        times = motion.t_s[i] / k[i]
        profiles.append(
            TimeOptimalProfile(
                distance_mm=float(distance[i]),
                station_s_mm=st.s_mm[i],
                station_t_s=times,
                station_speed_mm_s=motion.speed_mm_s[i] * k[i],
                interval_accel_mm_s2=motion.accel_mm_s2[i] * q[i],
                spans=tuple(_binding_spans(binding[i], times)),
                feasible=bool(feasible[i]),
                note=notes[i],
            )
        )
    return profiles


def time_optimal(
    robot: RobotConfig,
    start_mm: ArrayLike,
    end_mm: ArrayLike,
    v_max_mm_s: float | None = None,
    a_max_mm_s2: float | None = None,
    stations: int = DEFAULT_STATIONS,
) -> TimeOptimalProfile:
    """The fastest rest-to-rest motion from start_mm to end_mm (each shape (2,), mm)."""
    starts = as_points(start_mm, "start_mm")
    ends = as_points(end_mm, "end_mm")
    return time_optimal_profiles(robot, starts, ends, v_max_mm_s, a_max_mm_s2, stations)[0]


def build_time_optimal(
    spec: ProfileSpec, robot: RobotConfig, starts_mm: Array, ends_mm: Array
) -> list[Profile]:
    """The planner's builder for kind 'time_optimal': starts_mm, ends_mm (K, 2) -> K profiles."""
    return list(time_optimal_profiles(robot, starts_mm, ends_mm, spec.v_max_mm_s, spec.a_max_mm_s2))
