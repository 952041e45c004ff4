"""How long the platform sways after each stop of a plan, and when a picture is sharp.

Each segment's reference acceleration a(t) (the plan's samples) drives the sway modes
(``cdpr_core.sway``), at rest at the segment's start (a dwell that ends before the sway
has died out carries some over; not modelled): mode j obeys
q'' + 2 zeta w q' + w^2 q = -phi_jᵀ a(t). After the stop at T the mode rings down freely,

    q(T + t) = Im(C e^(lambda t)) / w_d,   C = integral of -phi_jᵀ a(tau) e^(lambda (T - tau)),

lambda = -zeta w + i w_d: displacement amplitude |C| / w_d and speed amplitude
w |C| / w_d, both decaying as e^(-zeta w t). The stiffness changes along the path: each
sample drives the modes of its own pose, and the phase a mode gathers to the stop is the
sum of its local poles. The blur of an exposure E starting t after arrival is at most E
times the peak speed, the root sum of squares of the modes' speed amplitudes (their
directions are orthogonal), over the camera's mm per pixel;
``settle_s`` is the first t where that bound is below ``max_blur_px`` (0 when it already
is at arrival). The bound is what the settle gate measures over a window of half a
period or more, so the two agree; a picture that happens to fall on a turning point of
the sway could be sharp earlier.

A stop whose dwell is shorter than settle_s + E holds longer (the gate waits), which
moves every later stop: ``time_to_last_sharp_s`` adds those waits up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from cdpr_core.camera import CameraSpec
from cdpr_core.robot import RobotConfig
from cdpr_core.sway import modes

if TYPE_CHECKING:
    from cdpr_core.planner import Plan

Array = NDArray[np.float64]


@dataclass(frozen=True)
class SettlePrediction:
    """Per segment end (a stop), K of them.

    stop_mm (K, 2); arrival_s (K,); dwell_s (K,); frequency_hz (K, 2) of the stop pose,
    lowest first; residual_mm (K, 2) and residual_speed_mm_s (K, 2): each mode's
    amplitude at arrival; decay_per_s (K, 2): zeta w; blur_px_at_arrival (K,): an
    exposure taken right at arrival; settle_s (K,): arrival to the first sharp exposure;
    exposure_s: the camera's.
    """

    stop_mm: Array
    arrival_s: Array
    dwell_s: Array
    frequency_hz: Array
    residual_mm: Array
    residual_speed_mm_s: Array
    decay_per_s: Array
    blur_px_at_arrival: Array
    settle_s: Array
    exposure_s: float

    @property
    def extra_hold_s(self) -> Array:
        """How much longer each stop with a dwell holds so its picture is sharp, s."""
        need = self.settle_s + self.exposure_s
        extra: Array = np.where(self.dwell_s > 0, np.maximum(need - self.dwell_s, 0.0), 0.0)
        return extra

    @property
    def time_to_last_sharp_s(self) -> float | None:
        """Plan time of the end of the last stop's sharp picture, waits included."""
        captures = np.flatnonzero(self.dwell_s > 0)
        if captures.size == 0:
            return None
        last = int(captures[-1])
        waits_before = float(self.extra_hold_s[:last].sum())
        return float(self.arrival_s[last] + waits_before + self.settle_s[last] + self.exposure_s)

    def to_dict(self, labels: list[str | None] | None = None) -> dict[str, Any]:
        def num(value: float) -> float | None:
            return float(value) if np.isfinite(value) else None

        stops = []
        for k in range(self.arrival_s.size):
            stops.append(
                {
                    "segment": k,
                    "label": labels[k] if labels else None,
                    "stop_mm": [float(self.stop_mm[k, 0]), float(self.stop_mm[k, 1])],
                    "arrival_s": float(self.arrival_s[k]),
                    "dwell_s": float(self.dwell_s[k]),
                    "lowest_mode_hz": num(self.frequency_hz[k, 0]),
                    "residual_mm": num(float(self.residual_mm[k].sum())),
                    "blur_px_at_arrival": num(self.blur_px_at_arrival[k]),
                    "settle_s": num(self.settle_s[k]),
                    "extra_hold_s": num(self.extra_hold_s[k]),
                }
            )
        last = self.time_to_last_sharp_s
        return {
            "exposure_s": self.exposure_s,
            "stops": stops,
            "time_to_last_sharp_s": None if last is None or not np.isfinite(last) else last,
            "extra_hold_s": num(float(self.extra_hold_s.sum())),
        }


def blur_bound_px(
    speed_mm_s: Array, decay_per_s: Array, after_s: Array, camera: CameraSpec
) -> Array:
    """E / (mm per px) times the platform's peak speed, t = after_s (K,) after arrival.

    The mode directions are orthogonal, so the speed is at most the root sum of squares of
    the modes' speed amplitudes speed_mm_s (K, M), each decaying at decay_per_s (K, M).
    """
    decayed = speed_mm_s * np.exp(-decay_per_s * after_s[:, None])
    speed = np.sqrt((decayed**2).sum(axis=1))
    blur: Array = speed * camera.exposure_s / camera.mm_per_px
    return blur


def settle_times_s(speed_mm_s: Array, decay_per_s: Array, camera: CameraSpec) -> Array:
    """First t >= 0 where ``blur_bound_px`` is below camera.max_blur_px, (K,) s.

    Bisection over all stops at once; NaN where a mode is unknown (a singular pose).
    """
    k = speed_mm_s.shape[0]
    limit = camera.max_blur_px
    blur0 = blur_bound_px(speed_mm_s, decay_per_s, np.zeros(k), camera)
    # Each of the M terms below limit / sqrt(M) is enough: an upper end for the bisection.
    m = speed_mm_s.shape[1]
    per_term = speed_mm_s * camera.exposure_s / camera.mm_per_px * math.sqrt(m) / limit
    with np.errstate(divide="ignore", invalid="ignore"):
        hi = np.nanmax(np.where(per_term > 1, np.log(per_term) / decay_per_s, 0.0), axis=1)
    hi = np.where(np.isfinite(hi), hi, 0.0)
    lo = np.zeros(k)
    for _ in range(60):  # 2^-60 of the bracket: far below a control cycle
        mid = 0.5 * (lo + hi)
        sharp = blur_bound_px(speed_mm_s, decay_per_s, mid, camera) <= limit
        hi = np.where(sharp, mid, hi)
        lo = np.where(sharp, lo, mid)
    out: Array = np.where(blur0 <= limit, 0.0, hi)
    return np.where(np.isfinite(blur0), out, np.nan)


# Samples further before a stop than this many decay times of its lowest mode add under
# e^-12 of their share to its residual: they are left out.
TAIL_DECAYS = 12.0
# The modes change slowly along a path: computed every 5 ms and held between.
MODE_STEP_S = 0.005
# Samples handled at once, to bound memory on the longest plans (2 M samples).
BLOCK_SAMPLES = 200_000


def residual_after_stops(
    robot: RobotConfig,
    t_s: Array,
    position_mm: Array,
    accel_mm_s2: Array,
    first_sample: NDArray[np.int64],
    last_sample: NDArray[np.int64],
    along_path: bool = True,
) -> tuple[Array, Array, Array, Array]:
    """Mode amplitudes at each stop from the reference motion of its segment.

    t_s (N,), position_mm and accel_mm_s2 (N, 2) on a uniform grid; segment k moves over
    samples first_sample[k] + 1 .. last_sample[k] and stops at position_mm[last_sample[k]].
    Each sample drives the modes of its own pose (the stiffness changes along the path:
    the phase a mode gathers is the integral of its local pole, lowest mode to lowest
    mode, directions matched to the stop's). Returns the stop's frequency_hz, residual_mm,
    residual_speed_mm_s and decay_per_s, each (K, 2). ``along_path=False`` holds the stop's
    modes over the whole segment (the single modelled mode a shaper is tuned to).
    """
    stop = modes(robot, position_mm[last_sample])
    ts = float(t_s[1] - t_s[0]) if t_s.size > 1 else 1.0
    decay = robot.sway_damping_ratio * stop.omega_rad_s[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        tail = np.where(decay > 0, np.ceil(TAIL_DECAYS / (decay * ts)), np.inf)
    counts = np.minimum(last_sample - first_sample, tail).astype(np.int64)
    c = np.zeros((counts.size, 2), dtype=np.complex128)
    begin = 0
    while begin < counts.size:  # groups of whole segments, about BLOCK_SAMPLES each
        total = np.cumsum(counts[begin:])
        end = begin + max(1, int(np.searchsorted(total, BLOCK_SAMPLES, side="right")))
        group = slice(begin, end)
        c[group] = _residual_sums(
            robot, ts, position_mm, accel_mm_s2, last_sample[group], counts[group],
            stop.shapes[group], along_path,
        )  # fmt: skip
        begin = end
    amplitude = np.abs(c) / stop.damped_omega_rad_s
    return (
        stop.frequency_hz,
        amplitude,
        stop.omega_rad_s * amplitude,
        robot.sway_damping_ratio * stop.omega_rad_s,
    )


def _residual_sums(
    robot: RobotConfig,
    ts: float,
    position_mm: Array,
    accel_mm_s2: Array,
    last_sample: NDArray[np.int64],
    counts: NDArray[np.int64],
    stop_shapes: Array,
    along_path: bool,
) -> NDArray[np.complex128]:
    """C of each mode of each stop (G, 2) from the last ``counts`` samples of its segment."""
    seg = np.repeat(np.arange(counts.size), counts)
    starts = np.repeat(np.cumsum(counts) - counts, counts)
    samples = np.repeat(last_sample - counts + 1, counts) + (np.arange(seg.size) - starts)
    step = max(1, round(MODE_STEP_S / ts))
    if along_path:  # the modes every ``step`` samples (the same grid for every segment)
        grid, where = np.unique(samples // step * step, return_inverse=True)
        coarse = modes(robot, position_mm[grid])
        shapes, poles = coarse.shapes[where], coarse.poles[where]
    else:
        held = modes(robot, position_mm[last_sample])
        shapes, poles = held.shapes[seg], held.poles[seg]
    # eigh leaves each direction's sign to chance: match the stop's
    sign = np.sign(np.einsum("nij,nij->nj", shapes, stop_shapes[seg]))
    shapes = shapes * np.where(sign == 0, 1.0, sign)[:, None, :]
    force = -np.einsum("nij,ni->nj", shapes, accel_mm_s2[samples])  # (n, 2) per mode
    # phase and decay from each sample to the stop: the sum of the later samples' poles
    with np.errstate(invalid="ignore"):
        pole_ts = poles * ts
        after = np.vstack([np.cumsum(pole_ts[::-1], axis=0)[::-1], np.zeros((1, 2))])
        seg_end = np.cumsum(counts) - 1  # index in ``samples`` of each segment's last one
        # strictly later samples of the same segment: after[i + 1] - after[end + 1]
        terms = force * np.exp(after[1:] - after[seg_end + 1][seg]) * ts
    first = np.cumsum(counts) - counts
    out: NDArray[np.complex128] = np.add.reduceat(terms, first, axis=0)
    return out


def predict_settle(plan: Plan) -> SettlePrediction:
    """The settle prediction at every stop of ``plan`` (its robot's camera and modes)."""
    robot = plan.robot
    segments = plan.segments
    first = np.array([s.first_sample for s in segments], dtype=np.int64)
    last = np.array([s.last_sample for s in segments], dtype=np.int64)
    stops = np.array([s.end_mm for s in segments], dtype=np.float64).reshape(-1, 2)
    dwell = np.array([w.dwell_s for w in plan.waypoints[1:]], dtype=np.float64)
    if not segments:
        empty = np.zeros((0, 2))
        return SettlePrediction(
            stops, np.zeros(0), dwell, empty, empty, empty, empty, np.zeros(0), np.zeros(0),
            robot.camera.exposure_s,
        )  # fmt: skip
    freq, residual, speed, decay = residual_after_stops(
        robot, plan.t_s, plan.position_mm, plan.accel_mm_s2, first, last
    )
    camera = robot.camera
    return SettlePrediction(
        stop_mm=stops,
        arrival_s=plan.t_s[last],
        dwell_s=dwell,
        frequency_hz=freq,
        residual_mm=residual,
        residual_speed_mm_s=speed,
        decay_per_s=decay,
        blur_px_at_arrival=blur_bound_px(speed, decay, np.zeros(last.size), camera),
        settle_s=settle_times_s(speed, decay, camera),
        exposure_s=camera.exposure_s,
    )


def settle_summary(plan: Plan) -> dict[str, Any]:
    """The plan's settle prediction (``Plan.settle``, computed once) as JSON, with the
    stops' labels."""
    return plan.settle.to_dict([w.label for w in plan.waypoints[1:]])
