"""The fastest visiting order of a mission's defects, with the mission's own profile.

``segment_times`` builds the pairwise matrix of move times between every two
waypoint positions (and the start) exactly as ``plan_mission`` times a
segment: the same profile builders (for ``time_optimal`` the real batched
solve, ``topp.time_optimal_profiles``), each move stretched to whole control
cycles the planner's way. All moves are timed at once, in chunks of
``CHUNK_SEGMENTS``, never one planner call per pair; each pair once, mirrored
(a move backwards takes the same time). Times are kept in whole control
cycles, so sums along an order are exact; the one batch-dependent case of
``time_optimal`` is re-timed per order (``planned_cycles``).

A move is also screened against every limit the planner checks (cable speeds
and accelerations, sensor speeds, tensions, the equal-thirds acceleration):
``time_optimal`` moves carry the solver's own verdict; the other kinds are
sampled at ``SCREEN_SAMPLES`` times per move plus both sides of every phase
edge. A move that fails costs ``PENALTY_CYCLES`` more, so an order avoids it
whenever some order can. The screening is not the planner's 1 kHz check: plan
the reordered mission (``reordered_mission``) as any other.

``fastest_order`` keeps the first waypoint first (the start) and reorders the
others:

- up to ``EXACT_LIMIT`` defects, exactly: dynamic programming over subsets
  (Held-Karp), vectorized over all subsets of one size at a time;
- beyond, a local search: nearest-neighbour and the given order as starts,
  2-opt and Or-opt (blocks of 1 to 3, either way round) with every move of a
  kind evaluated at once from prefix sums of the matrix along the route, then
  double-bridge kicks (iterated local search, seeded, so repeatable on one
  machine) until ``time_budget_s``, ``_PATIENCE`` kicks without a gain, or a
  route meets the lower bound (it is then optimal). The bound is the Held-Karp
  1-tree bound (subgradient on node penalties) on the symmetric matrix
  min(T, T^T), which bounds the directed route too.

Waypoints at one position (a double click, or a loop written back to the
start) are one stop: the planner merges consecutive ones and keeps the longer
dwell, so the route visits them together. Dwells do not depend on the order;
every reported time includes them, as ``plan_mission(...).duration_s`` does.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from cdpr_core.errors import InputError
from cdpr_core.kinematics import cable_state
from cdpr_core.mission import Mission, ProfileSpec
from cdpr_core.planner import GENERIC_PROFILES
from cdpr_core.profiles import (
    TimeScaled,
    equal_thirds_params,
    trapezoid_params,
    trapezoid_samples,
)
from cdpr_core.robot import RobotConfig
from cdpr_core.statics import tensions_from_geometry
from cdpr_core.topp import TimeOptimalProfile

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]
Progress = Callable[[float], None]

EXACT_LIMIT = 10  # defects ordered exactly; beyond, local search with a lower bound
MAX_EXACT_LIMIT = 16  # Held-Karp holds 2^n x n costs: 16 defects are ~8 MB, 20 would be ~1 GB
MAX_FASTEST_DEFECTS = 200  # 20,100 moves to time: ~14 s of CPU with time_optimal
CHUNK_SEGMENTS = 512  # moves timed per batch: bounds the solver's memory (~60 MB)
SCREEN_SAMPLES = 64
PENALTY_CYCLES = 1e9  # added per move that fails the screening (whole cycles, exact)


def default_time_budget_s(n_defects: int) -> float:
    """The local search's default wall-time budget: 0.3 s up to 20 defects, 0.02 s more
    per defect beyond, at most 2 s (the bench: 20 defects in under 1 s, 50 under 5 s)."""
    return min(2.0, 0.3 + 0.02 * max(n_defects - 20, 0))


_PATIENCE = 200  # kicks without a gain before the local search stops early
_BOUND_ROUNDS = 150  # subgradient steps of the 1-tree bound
_GAIN = -0.5  # costs are whole cycles: a move gains when its delta is below this


@dataclass(frozen=True)
class SegmentTimes:
    """Move times between the distinct waypoint positions of a mission ("stops").

    points_mm (m, 2): the stops, stop 0 at the first waypoint; stop_of (n_wp,): the
    stop of each waypoint; move_cycles (m, m): whole control cycles of the move
    from stop i to stop j (0 on the diagonal); feasible (m, m): the move passed
    the screening; dwell_cycles (n_wp,): each waypoint's dwell in cycles.
    """

    rate_hz: float
    points_mm: Array
    stop_of: IntArray
    move_cycles: Array
    feasible: BoolArray
    dwell_cycles: Array

    @property
    def cost_cycles(self) -> Array:
        """What the ordering minimizes: cycles, plus PENALTY_CYCLES per screened-out move."""
        cost: Array = self.move_cycles + PENALTY_CYCLES * ~self.feasible
        return cost

    def _parts(self, order: Sequence[int]) -> tuple[IntArray, Array]:
        """Stops along ``order`` and the dwell cycles of each entry, as the planner counts
        them: a repeated 0 (the return to the start of a closed route) does not dwell."""
        idx = np.asarray(order, dtype=np.int64)
        dwell = self.dwell_cycles[idx]
        dwell[1:][idx[1:] == 0] = 0.0
        return self.stop_of[idx], dwell

    def route_cycles(self, order: Sequence[int]) -> float:
        """Control cycles of a plan visiting the waypoints in ``order`` (indices), dwells
        included; consecutive waypoints at one stop merge, keeping the longer dwell."""
        stops, dwell = self._parts(order)
        starts = np.flatnonzero(np.concatenate([[True], stops[1:] != stops[:-1]]))
        dwells = float(np.maximum.reduceat(dwell, starts).sum())
        return dwells + float(self.move_cycles[stops[:-1], stops[1:]].sum())

    def route_time_s(self, order: Sequence[int]) -> float:
        """``plan_mission`` duration of the mission in ``order``, s."""
        return self.route_cycles(order) / self.rate_hz

    def screened_out(self, order: Sequence[int]) -> list[tuple[int, int]]:
        """Consecutive waypoints of ``order`` whose move failed the screening."""
        stops, _ = self._parts(order)
        bad = ~self.feasible[stops[:-1], stops[1:]]
        return [(int(order[k]), int(order[k + 1])) for k in np.flatnonzero(bad).tolist()]


def _stops(points: Array) -> tuple[Array, IntArray]:
    """Distinct positions in order of first appearance, and the stop of each point."""
    _, first, inverse = np.unique(points, axis=0, return_index=True, return_inverse=True)
    rank = np.empty(first.size, dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(first.size)
    stop_of = rank[inverse.reshape(-1)]
    return points[np.sort(first)], stop_of.astype(np.int64)


def _move_cycles(nominal_s: Array, rate_hz: float) -> Array:
    """Whole control cycles of each move, at least one: the planner's rounding
    (planner._cycles_within_budget), without its whole-mission sample budget."""
    with np.errstate(over="ignore", invalid="ignore"):
        cycles: Array = np.maximum(np.ceil(nominal_s * rate_hz - 1e-9), 1.0)
    return np.where(np.isfinite(cycles) & (nominal_s >= 0), cycles, np.inf)


def _within(value: Array, limit: float, *, absolute: bool = True, low: bool = False) -> BoolArray:
    """The planner's comparison (checks._Check.passes): tolerance 1e-9 relative, NaN fails."""
    tol = 1e-9 * max(abs(limit), 1.0)
    if low:
        return np.asarray(value >= limit - tol)
    v = np.abs(value) if absolute else value
    return np.asarray(v <= limit + tol)


def _screen(
    robot: RobotConfig, starts: Array, ends: Array, s: Array, v: Array, a: Array
) -> BoolArray:
    """Which moves (K,) keep every sampled limit: path s, v, a sampled (K, S)."""
    delta = ends - starts
    direction = delta / np.hypot(delta[:, 0], delta[:, 1])[:, None]
    nx, ny = direction[:, 0, None], direction[:, 1, None]
    x = (starts[:, 0, None] + s * nx).ravel()
    y = (starts[:, 1, None] + s * ny).ravel()
    vel = np.stack([(v * nx).ravel(), (v * ny).ravel()])
    acc = np.stack([(a * nx).ravel(), (a * ny).ravel()])
    with np.errstate(divide="ignore", invalid="ignore"):
        _, speed, accel, ux, uy = cable_state(robot, x, y, vel, acc)
        tension = tensions_from_geometry(robot, ux, uy, acc)
    ok = (
        _within(speed[1], robot.cable_speed_max_mm_s)
        & _within(speed[2], robot.cable_speed_max_mm_s)
        & _within(accel[1], robot.planned_cable_accel_max_mm_s2)
        & _within(accel[2], robot.planned_cable_accel_max_mm_s2)
        & _within(speed[0], robot.sensor_speed_max_mm_s)
        & _within(speed[3], robot.sensor_speed_max_mm_s)
        & _within(tension[0], robot.tension_min_n, low=True)
        & _within(tension[1], robot.tension_min_n, low=True)
        & _within(tension[0], robot.tension_max_n, absolute=False)
        & _within(tension[1], robot.tension_max_n, absolute=False)
    )
    out: BoolArray = np.asarray(ok.reshape(s.shape).all(axis=1))
    return out


def _sample_times(duration_s: Array, edges_s: Array) -> Array:
    """SCREEN_SAMPLES uniform times per move (K,), plus just before and after each phase
    edge (K, E), where accelerations jump: (K, S)."""
    uniform = duration_s[:, None] * np.linspace(0.0, 1.0, SCREEN_SAMPLES)[None, :]
    eps = 1e-9 * duration_s[:, None]
    both = np.concatenate([edges_s - eps, edges_s + eps], axis=1)
    out: Array = np.clip(np.concatenate([uniform, both], axis=1), 0.0, duration_s[:, None])
    return out


def _time_chunk(
    spec: ProfileSpec, robot: RobotConfig, starts: Array, ends: Array, rate_hz: float
) -> tuple[Array, BoolArray]:
    """Cycles and screening verdict of K moves (K, 2) -> (K,), (K,)."""
    delta = ends - starts
    length = np.hypot(delta[:, 0], delta[:, 1])
    builder = GENERIC_PROFILES.get(spec.kind)
    if builder is None:  # trapezoid kinds: closed form over all moves, as the planner does
        v_max, a_max = spec.v_max_mm_s, spec.a_max_mm_s2
        if v_max is None or a_max is None:  # ProfileSpec refuses this already
            raise InputError(f"v_max_mm_s and a_max_mm_s2 are needed for {spec.kind}", "profile")
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            if spec.kind == "equal_thirds":
                cruise, accel = equal_thirds_params(length, v_max)
            else:
                cruise, accel = trapezoid_params(length, v_max, a_max)
            nominal = length / cruise + cruise / accel
        cycles = _move_cycles(nominal, rate_hz)
        stretch = nominal / (cycles / rate_hz)  # the planner's stretch to whole cycles
        cruise, accel, duration = cruise * stretch, accel * stretch**2, cycles / rate_hz
        t_a = cruise / accel
        t = _sample_times(duration, np.stack([t_a, duration - t_a], axis=1))
        s, v, a = trapezoid_samples(
            t, length[:, None], cruise[:, None], accel[:, None], duration[:, None]
        )
        ok = _screen(robot, starts, ends, s, v, a) & np.isfinite(cycles)
        if spec.kind == "equal_thirds":  # its acceleration is set by the move: checks.py
            ok &= accel <= a_max * (1 + 1e-9)
        return cycles, ok
    shapes = builder(spec, robot, starts, ends)
    nominal = np.array([shape.duration_s for shape in shapes], dtype=np.float64)
    cycles = _move_cycles(nominal, rate_hz)
    if spec.kind == "time_optimal":  # the solver verified every limit itself
        verdict = [not isinstance(p, TimeOptimalProfile) or p.feasible for p in shapes]
        return cycles, np.asarray(verdict, dtype=np.bool_) & np.isfinite(cycles)
    duration = cycles / rate_hz
    t = _sample_times(duration, np.zeros((length.size, 0)))
    sva = np.empty((3, *t.shape))
    for k, shape in enumerate(shapes):  # one vectorized evaluation per move, as the planner
        sva[:, k] = TimeScaled(shape, float(duration[k])).evaluate(t[k])
    return cycles, _screen(robot, starts, ends, *sva) & np.isfinite(cycles)


def segment_times(
    mission: Mission,
    robot: RobotConfig | None = None,
    *,
    progress: Progress | None = None,
    chunk: int = CHUNK_SEGMENTS,
    both_ways: bool = False,
) -> SegmentTimes:
    """Move times between every two distinct waypoint positions of ``mission``, timed in
    batches of ``chunk`` moves with the mission's profile on ``robot`` (default: the
    mission's, else the default robot). ``progress(fraction)`` after each batch.

    A rest-to-rest move played backwards is the move the other way with the same
    speeds and the same accelerations at every pose, so it meets the same limits in the
    same time: each pair is timed once and mirrored (the solver agrees to 1e-14
    relative). ``both_ways`` times every move in its own direction instead.
    """
    robot = robot or mission.robot or RobotConfig()
    rate = mission.control_rate_hz
    points = np.array([w.frame_mm for w in mission.waypoints], dtype=np.float64)
    stops, stop_of = _stops(points)
    m = stops.shape[0]
    pairs = ~np.eye(m, dtype=np.bool_) if both_ways else np.triu(np.ones((m, m), np.bool_), 1)
    i, j = np.nonzero(pairs)
    cycles = np.zeros((m, m))
    feasible = np.ones((m, m), dtype=np.bool_)
    for first in range(0, i.size, chunk):  # a batch at a time: memory, and progress
        ii, jj = i[first : first + chunk], j[first : first + chunk]
        cycles[ii, jj], feasible[ii, jj] = _time_chunk(
            mission.profile, robot, stops[ii], stops[jj], rate
        )
        if progress is not None:
            progress(min(first + chunk, i.size) / i.size)
    if not both_ways:
        cycles += cycles.T
        feasible &= feasible.T
    never = np.argwhere(~np.isfinite(cycles))
    if never.size:
        a, b = (int(k) for k in never[0])
        raise InputError(
            f"the move from ({stops[a, 0]:g}, {stops[a, 1]:g}) to ({stops[b, 0]:g}, "
            f"{stops[b, 1]:g}) mm would never end: the profile's limits are too small",
            "profile",
        )
    dwell = np.array([w.dwell_s for w in mission.waypoints], dtype=np.float64)
    dwell_cycles = np.ceil(dwell * rate - 1e-9)  # the planner's rounding of a dwell
    return SegmentTimes(rate, stops, stop_of, cycles, feasible, dwell_cycles)


def planned_cycles(
    times: SegmentTimes, spec: ProfileSpec, robot: RobotConfig, order: Sequence[int]
) -> float:
    """Control cycles of the plan of ``order``, exactly as ``plan_mission`` counts them.

    The matrix is exact for every kind but one case: a time_optimal move that crosses
    a pose the platform cannot hold still in is solved with its tension limits
    tightened by a factor set by the shortest move of the same batch (topp.py), so its
    time depends on the other moves timed with it (a few per cent; about 3 in 10,000
    pairs of the bench's sets). For time_optimal the order's own moves are therefore
    solved again as one batch, the planner's batch.
    """
    if spec.kind != "time_optimal" or len(order) < 2:
        return times.route_cycles(order)
    stops, _ = times._parts(order)
    stops = stops[np.concatenate([[True], stops[1:] != stops[:-1]])]  # the planner's merge
    if stops.size < 2:
        return times.route_cycles(order)
    shapes = GENERIC_PROFILES[spec.kind](
        spec, robot, times.points_mm[stops[:-1]], times.points_mm[stops[1:]]
    )
    nominal = np.array([shape.duration_s for shape in shapes], dtype=np.float64)
    matrix = float(times.move_cycles[stops[:-1], stops[1:]].sum())
    return times.route_cycles(order) - matrix + float(_move_cycles(nominal, times.rate_hz).sum())


# --- ordering the stops: stop 0 first; ``back`` (m,) is the cost of ending at each stop.


def _held_karp(cost: Array, back: Array) -> tuple[IntArray, float]:
    """The cheapest order of stops 1..m-1 from stop 0: dynamic programming over subsets,
    all subsets of one size at once. best[mask, j]: cheapest path from stop 0 through the
    stops of ``mask`` (bit k: stop k + 1) ending at stop j + 1."""
    n = cost.shape[0] - 1
    if n == 0:
        return np.zeros(0, dtype=np.int64), 0.0
    inner = cost[1:, 1:]
    bits = np.left_shift(1, np.arange(n, dtype=np.int64))
    masks = np.arange(1 << n, dtype=np.int64)
    size = ((masks[:, None] & bits[None, :]) != 0).sum(axis=1)
    best = np.full((1 << n, n), np.inf)
    came = np.full((1 << n, n), -1, dtype=np.int64)
    best[bits, np.arange(n)] = cost[0, 1:]
    for k in range(2, n + 1):  # one step per subset size; each step is vectorized
        layer = masks[size == k]
        has = (layer[:, None] & bits[None, :]) != 0  # (L, n): j in the subset
        prev = layer[:, None] ^ bits[None, :]  # the subset before arriving at j
        total = best[prev] + inner.T[None, :, :]  # (L, j, i): ... -> i -> j
        i_best = np.argmin(total, axis=2)
        value = np.take_along_axis(total, i_best[..., None], axis=2)[..., 0]
        rows = np.broadcast_to(layer[:, None], has.shape)[has]
        cols = np.broadcast_to(np.arange(n), has.shape)[has]
        best[rows, cols] = value[has]
        came[rows, cols] = i_best[has]
    full = (1 << n) - 1
    ends = best[full] + back[1:]
    j = int(np.argmin(ends))
    route = []
    mask = full
    while j >= 0:  # walk back through the table: n steps
        route.append(j + 1)
        j, mask = int(came[mask, j]), mask ^ (1 << j)
    return np.array(route[::-1], dtype=np.int64), float(ends.min())


def _nearest_neighbour(cost: Array) -> IntArray:
    """Greedy: always the cheapest move to a stop not yet visited."""
    m = cost.shape[0]
    left = np.ones(m, dtype=np.bool_)
    left[0] = False
    at, route = 0, []
    for _ in range(m - 1):  # one step per stop, each an argmin over the others
        at = int(np.argmin(np.where(left, cost[at], np.inf)))
        route.append(at)
        left[at] = False
    return np.array(route, dtype=np.int64)


def _augmented(cost: Array, back: Array) -> Array:
    """The cost matrix with an end stop E = m: stop -> E costs ``back``; E never leaves."""
    m = cost.shape[0]
    out = np.full((m + 1, m + 1), PENALTY_CYCLES * 1e3)
    out[:m, :m] = cost
    out[:m, m] = back
    return out


def _best_move(aug: Array, tour: IntArray) -> tuple[float, tuple[Any, ...]]:
    """The best 2-opt or Or-opt move on ``tour`` = [0, route..., E], all evaluated at once.

    With F[k], R[k] the costs of the first k edges forward and each reversed, the
    stretch between positions i < j costs F[j] - F[i] forward and R[j] - R[i] reversed.
    """
    n = tour.size - 2  # movable positions 1..n
    edge = aug[tour[:-1], tour[1:]]
    redge = aug[tour[1:], tour[:-1]]
    fwd = np.concatenate([[0.0], np.cumsum(edge)])
    rev = np.concatenate([[0.0], np.cumsum(redge)])
    best: tuple[float, tuple[Any, ...]] = (0.0, ())
    pos = np.arange(1, n + 1)
    # 2-opt: reverse tour[i..j].
    i, j = pos[:, None], pos[None, :]
    delta = (
        aug[tour[i - 1], tour[j]]
        + aug[tour[i], tour[j + 1]]
        - edge[i - 1]
        - edge[j]
        + (rev[j] - rev[i])
        - (fwd[j] - fwd[i])
    )
    delta = np.where(j > i, delta, np.inf)
    k = int(np.argmin(delta))
    if delta.flat[k] < best[0]:
        best = (float(delta.flat[k]), ("2opt", int(k // n) + 1, int(k % n) + 1))
    # Or-opt: move the block tour[i..i+L-1] between tour[p] and tour[p+1], either way round.
    for block in (1, 2, 3):
        if block > n:
            break
        i = np.arange(1, n - block + 2)[:, None]  # block starts
        last = i + block - 1
        p = np.arange(0, n + 1)[None, :]  # insertion edges p -> p + 1
        a, z, b0, b1 = tour[i - 1], tour[last + 1], tour[i], tour[last]
        pp, qq = tour[p], tour[p + 1]
        removed = aug[a, z] - edge[i - 1] - edge[last]
        inside_fwd = fwd[last] - fwd[i]
        inside_rev = rev[last] - rev[i]
        ahead = aug[pp, b0] + aug[b1, qq] - edge[p]
        turned = aug[pp, b1] + aug[b0, qq] - edge[p] + inside_rev - inside_fwd
        allowed = (p <= i - 2) | (p >= last + 1)
        for flip, gain in ((False, ahead), (True, turned)):
            delta = np.where(allowed, removed + gain, np.inf)
            k = int(np.argmin(delta))
            if delta.flat[k] < best[0]:
                cols = delta.shape[1]
                best = (
                    float(delta.flat[k]),
                    ("or", int(k // cols) + 1, block, int(k % cols), flip),
                )
    return best


def _apply(tour: IntArray, move: tuple[Any, ...]) -> IntArray:
    if move[0] == "2opt":
        _, i, j = move
        out = tour.copy()
        out[i : j + 1] = tour[i : j + 1][::-1]
        return out
    _, i, block, p, flip = move
    piece = tour[i : i + block][::-1] if flip else tour[i : i + block]
    rest = np.concatenate([tour[:i], tour[i + block :]])
    at = p + 1 if p < i else p + 1 - block  # the edge's end in ``rest``
    return np.concatenate([rest[:at], piece, rest[at:]])


def _descend(aug: Array, tour: IntArray) -> IntArray:
    """Best-improvement 2-opt / Or-opt until no move gains a whole cycle."""
    while True:
        gain, move = _best_move(aug, tour)
        if gain >= _GAIN:
            return tour
        tour = _apply(tour, move)


def _tour_cost(aug: Array, tour: IntArray) -> float:
    return float(aug[tour[:-1], tour[1:]].sum())


def _local_search(
    aug: Array,
    tours: list[IntArray],
    time_budget_s: float,
    progress: Progress | None,
    stop_at: float = -math.inf,
    seed: int = 0,
) -> IntArray:
    """Iterated local search from the best of ``tours`` (local optima, [0, ..., E]) until
    ``time_budget_s``, _PATIENCE kicks without a gain, or a route costs ``stop_at``."""
    began = time.perf_counter()
    best = min(tours, key=lambda t: _tour_cost(aug, t))
    best_cost = _tour_cost(aug, best)
    n = best.size - 2
    rng = np.random.default_rng(seed)
    idle = 0
    while n >= 4 and idle < _PATIENCE and best_cost > stop_at:  # a double bridge: 4 pieces
        spent = time.perf_counter() - began
        if spent >= time_budget_s:
            break
        if progress is not None:
            progress(spent / time_budget_s)
        # Double bridge: A B C D -> A C B D, a kick 2-opt and Or-opt cannot undo in one move.
        c1, c2, c3 = np.sort(rng.choice(np.arange(2, n + 1), 3, replace=False))
        route = best[1:-1]
        kicked = np.concatenate(
            [[0], route[: c1 - 1], route[c2 - 1 : c3 - 1], route[c1 - 1 : c2 - 1],
             route[c3 - 1 :], [best[-1]]]
        )  # fmt: skip
        tour = _descend(aug, kicked)
        tour_cost = _tour_cost(aug, tour)
        idle = 0 if tour_cost < best_cost + _GAIN else idle + 1
        if tour_cost <= best_cost:
            best, best_cost = tour, tour_cost
    return best


def _mst(weight: Array) -> tuple[float, Array]:
    """Prim's minimum spanning tree of a complete graph (k, k): its cost and node degrees."""
    k = weight.shape[0]
    in_tree = np.zeros(k, dtype=np.bool_)
    in_tree[0] = True
    near = weight[0].copy()
    parent = np.zeros(k, dtype=np.int64)
    degree = np.zeros(k)
    total = 0.0
    for _ in range(k - 1):  # one node joins per step; each step is vectorized over nodes
        j = int(np.argmin(np.where(in_tree, np.inf, near)))
        total += float(near[j])
        degree[j] += 1
        degree[parent[j]] += 1
        in_tree[j] = True
        closer = weight[j] < near
        near = np.where(closer, weight[j], near)
        parent = np.where(closer, j, parent)
    return total, degree


def _one_tree_bound(cost: Array, closed: bool, upper: float) -> float:
    """Held-Karp 1-tree lower bound on the cheapest route over min(T, T^T).

    Closed: a tour through stop 0, the special node 0 with its two cheapest edges.
    Open: a path from stop 0 is a tour through an extra node E joined to stop 0 and to
    the path's end at no cost: an MST on the stops, plus those two edges of E. Node
    penalties pi change every tour by 2 sum(pi) only, so any pi gives a bound; the
    subgradient (degree - 2) steps towards the best one.
    """
    sym = np.minimum(cost, cost.T)
    m = sym.shape[0]
    if m <= 2:
        return float(sym[0, 1:].sum()) if not closed else float(2 * sym[0, 1:].sum())
    pi = np.zeros(m)
    best = -np.inf
    scale = 2.0
    stalled = 0
    for _ in range(_BOUND_ROUNDS):
        w = sym + pi[:, None] + pi[None, :]
        if closed:
            tree, degree = _mst(w[1:, 1:])
            two = np.sort(w[0, 1:])[:2]
            value = tree + float(two.sum()) - 2 * pi.sum()
            degree = np.concatenate([[2.0], degree])
            degree[1:][np.argsort(w[0, 1:])[:2]] += 1
        else:
            tree, degree = _mst(w)
            # E's edges: to stop 0 and to the path's end j (0 + pi_j); E's own penalty is 0.
            j = 1 + int(np.argmin(pi[1:]))
            value = tree + pi[0] + pi[j] - 2 * pi.sum()
            degree[0] += 1
            degree[j] += 1
        if value > best + 1e-9:
            best, stalled = value, 0
        else:
            stalled += 1
            if stalled >= 10:  # the classic schedule: halve the step when it stops helping
                scale, stalled = scale / 2, 0
        grad = degree - 2.0
        norm = float(grad @ grad)
        if norm == 0 or upper - value <= 0.5:  # a tour, or within a cycle of the route
            break
        pi += scale * (upper - value) / norm * grad
    return math.ceil(best - 1e-6)  # every route costs whole cycles


@dataclass(frozen=True)
class RouteResult:
    """The fastest order found. ``order`` indexes the given waypoints, 0 first; a closed
    route ends back at the start (with index 0 again, unless a given waypoint is there).

    Times include every dwell, as ``plan_mission(...).duration_s``. ``lower_bound_s``:
    no order is faster (the optimum itself when ``method`` is "exact");
    ``gap_fraction``: gap_s over the route's travel time (dwells excluded).
    """

    order: list[int]
    closed: bool
    method: Literal["exact", "local search"]
    given_time_s: float
    time_s: float
    time_saved_s: float
    nearest_neighbour_time_s: float
    lower_bound_s: float
    gap_s: float
    gap_fraction: float
    dwell_s: float
    n_defects: int
    exact_limit: int
    screened_out: list[tuple[int, int]] = field(default_factory=list)
    matrix_s: float = 0.0
    search_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "order": list(self.order),
            "closed": self.closed,
            "method": self.method,
            "given_time_s": self.given_time_s,
            "time_s": self.time_s,
            "time_saved_s": self.time_saved_s,
            "nearest_neighbour_time_s": self.nearest_neighbour_time_s,
            "lower_bound_s": self.lower_bound_s,
            "gap_s": self.gap_s,
            "gap_fraction": self.gap_fraction,
            "dwell_s": self.dwell_s,
            "n_defects": self.n_defects,
            "exact_limit": self.exact_limit,
            "screened_out": [list(pair) for pair in self.screened_out],
        }


def _expand(times: SegmentTimes, route: IntArray, closed: bool) -> list[int]:
    """Waypoint indices of a route of stops: each stop's waypoints together, in given order.
    The start's other waypoints come right after it (open) or close the loop (closed)."""
    members: list[list[int]] = [[] for _ in range(times.points_mm.shape[0])]
    for index, stop in enumerate(times.stop_of.tolist()):
        members[stop].append(index)
    home = members[0][1:]
    order = [0] + ([] if closed else home)
    for stop in route.tolist():
        order += members[stop]
    if closed:
        order += home or [0]
    return order


def fastest_order(
    mission: Mission,
    robot: RobotConfig | None = None,
    *,
    closed: bool = False,
    time_budget_s: float | None = None,
    exact_limit: int = EXACT_LIMIT,
    progress: Progress | None = None,
    times: SegmentTimes | None = None,
) -> RouteResult:
    """The order of the mission's waypoints that the planner times fastest.

    The first waypoint stays first (the start); the others are reordered. Open route by
    default; ``closed`` returns to the start. Up to ``exact_limit`` defects (distinct
    positions after the start) the order is optimal; beyond, a local search runs for up
    to ``time_budget_s`` (default: ``default_time_budget_s``) and the gap to a lower
    bound is reported. ``progress(fraction)``
    is called as the work advances. ``times``: a matrix already built for this mission.
    """
    n_defects = len(mission.waypoints) - 1
    if n_defects > MAX_FASTEST_DEFECTS:
        raise InputError(
            f"fastest order takes at most {MAX_FASTEST_DEFECTS} defects after the start, "
            f"got {n_defects}: split the mission",
            "waypoints",
        )
    if not 0 <= exact_limit <= MAX_EXACT_LIMIT:
        raise InputError(f"must be 0 to {MAX_EXACT_LIMIT}, got {exact_limit}", "exact_limit")
    if time_budget_s is None:
        time_budget_s = default_time_budget_s(n_defects)
    if not (math.isfinite(time_budget_s) and time_budget_s >= 0):
        raise InputError(
            f"must be a finite number of seconds >= 0, got {time_budget_s}", "time_budget_s"
        )
    began = time.perf_counter()
    share = 0.6  # of the progress bar: the matrix, then the search

    def report(start: float, width: float) -> Progress | None:
        if progress is None:
            return None
        hook = progress
        return lambda fraction: hook(start + width * min(max(fraction, 0.0), 1.0))

    if times is None:
        times = segment_times(mission, robot, progress=report(0.0, share))
    matrix_s = time.perf_counter() - began
    cost = times.cost_cycles
    m = cost.shape[0]
    back = cost[:, 0].copy() if closed else np.zeros(m)
    nearest = _nearest_neighbour(cost)
    bound = math.nan
    if m - 1 <= exact_limit:
        route, _ = _held_karp(cost, back)
        method: Literal["exact", "local search"] = "exact"
    else:
        given_stops = times.stop_of[1:][times.stop_of[1:] != 0]
        given_route = given_stops[np.sort(np.unique(given_stops, return_index=True)[1])]
        aug = _augmented(cost, back)
        tours = [_descend(aug, np.concatenate([[0], r, [m]])) for r in (nearest, given_route)]
        # The bound first: a route that meets it is optimal and ends the search at once.
        travel_back = times.move_cycles[:, 0] if closed else np.zeros(m)
        upper = min(_tour_cost(_augmented(times.move_cycles, travel_back), t) for t in tours)
        bound = _one_tree_bound(times.move_cycles, closed, upper)
        tour = _local_search(aug, tours, time_budget_s, report(share, 1.0 - share), bound)
        route = tour[1:-1]
        method = "local search"
    search_s = time.perf_counter() - began - matrix_s

    given = list(range(n_defects + 1))
    if closed and times.stop_of[-1] != 0:
        given.append(0)
    order = _expand(times, route, closed)

    robot = robot or mission.robot or RobotConfig()
    rate = times.rate_hz

    solved: dict[tuple[int, ...], float] = {}

    def planned(o: Sequence[int]) -> float:
        # Each order once: for time_optimal every call is a solver batch (the given and
        # the chosen order were solved twice, and the chosen one is often nearest's).
        key = tuple(int(i) for i in o)
        if key not in solved:
            solved[key] = planned_cycles(times, mission.profile, robot, o)
        return solved[key]

    def objective(o: Sequence[int]) -> float:
        return planned(o) + PENALTY_CYCLES * len(times.screened_out(o))

    given_cycles, order_cycles = planned(given), planned(order)
    if objective(given) < objective(order):  # never worse than what the operator clicked
        order, order_cycles = given, given_cycles
    time_s = order_cycles / rate
    dwell_cycles = times.route_cycles(order) - _travel(times, order)
    travel = order_cycles - dwell_cycles
    # The bound is on travel cycles alone: it holds for every order, screened out or not.
    exact = method == "exact"
    lower = time_s if exact else min(time_s, (dwell_cycles + min(bound, travel)) / rate)
    gap = time_s - lower
    if progress is not None:
        progress(1.0)
    return RouteResult(
        order=order,
        closed=closed,
        method=method,
        given_time_s=given_cycles / rate,
        time_s=time_s,
        time_saved_s=(given_cycles - order_cycles) / rate,
        nearest_neighbour_time_s=planned(_expand(times, nearest, closed)) / rate,
        lower_bound_s=lower,
        gap_s=gap,
        gap_fraction=gap / (travel / rate) if travel > 0 else 0.0,
        dwell_s=dwell_cycles / rate,
        n_defects=n_defects,
        exact_limit=exact_limit,
        screened_out=times.screened_out(order),
        matrix_s=matrix_s,
        search_s=search_s,
    )


def _travel(times: SegmentTimes, order: Sequence[int]) -> float:
    """Cycles spent moving along ``order`` (dwells excluded)."""
    stops = times.stop_of[np.asarray(order, dtype=np.int64)]
    return float(times.move_cycles[stops[:-1], stops[1:]].sum())


def reordered_mission(mission: Mission, order: Sequence[int]) -> Mission:
    """``mission`` with its waypoints in ``order``; each keeps its label and dwell. A
    repeated 0 (the return of a closed route) is the start again, without its dwell."""
    n = len(mission.waypoints)
    named = list(order[:n])
    extra = list(order[n:])
    if named[:1] != [0] or sorted(named) != list(range(n)) or extra not in ([], [0]):
        raise InputError("must start with 0 and name every waypoint", "order")
    waypoints = [mission.waypoints[i] for i in order]
    waypoints[1:] = [
        w.model_copy(update={"dwell_s": 0.0}) if i == 0 else w
        for i, w in zip(order[1:], waypoints[1:], strict=True)
    ]
    return mission.model_copy(update={"waypoints": waypoints})
