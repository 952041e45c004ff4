"""Where the frame must stand: reach of a wall point, and stations for a whole wall.

A wall point is reached at a station when the platform can hold still there
(``cdpr_core.statics``: both driven tensions in range, the edge margin kept) and
the frame stays on the wall. ``reach_problem`` says in words how far off a
target is and where the frame would have to stand; ``propose_stations`` covers a
list of defects with few stations and gives a lower bound beside the count.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_core.errors import InputError
from cdpr_core.plant import (
    Array,
    IntArray,
    Plant,
    Station,
    Wall,
    as_finite,
    as_tube_numbers,
    broadcast_named,
    distance_words,
    elevation_words,
)
from cdpr_core.robot import RobotConfig
from cdpr_core.statics import (
    driven_tensions_n,
    inside_margin,
    pose_problems,
    tension_margin_n,
    workspace_map,
)

MAX_DEFECTS = 5_000


def feasible_in_frame(robot: RobotConfig, p_mm: Array) -> NDArray[np.bool_]:
    """True where the platform can hold still at frame points p (N, 2): strictly inside the
    frame, the edge margin kept, both driven tensions in range (pose_problems' rules)."""
    x, y = p_mm[:, 0], p_mm[:, 1]
    inside = (x > 0) & (x < robot.frame_width_mm) & (y > 0) & (y < robot.frame_height_mm)
    ok = inside & inside_margin(robot, p_mm)
    if ok.any():
        tension = driven_tensions_n(robot, p_mm[ok], np.zeros((int(ok.sum()), 2)))
        ok[ok] = tension_margin_n(robot, tension) >= 0
    return ok


def _origin_range(wall: Wall, robot: RobotConfig) -> tuple[float, float, float, float]:
    """Lowest and highest frame_origin_u_mm and frame_origin_elevation_mm on the wall."""
    return (
        0.0,
        wall.width_mm - robot.frame_width_mm,
        wall.elevation_bottom_mm,
        wall.elevation_top_mm - robot.frame_height_mm,
    )


def stations_reaching(
    robot: RobotConfig, wall: Wall, u_mm: float, elevation_mm: float, step_mm: float = 10.0
) -> Array:
    """Station origins (K, 2) (u, elevation), on a ``step_mm`` grid, at which the frame stays
    on the wall and the platform can hold still at the wall point (u, elevation)."""
    u_lo, u_hi, e_lo, e_hi = _origin_range(wall, robot)
    if u_hi < u_lo or e_hi < e_lo:
        return np.empty((0, 2))  # the frame is larger than the wall
    # The point lies in the frame only for origins within one frame size below it.
    us = np.arange(
        np.ceil(max(u_lo, u_mm - robot.frame_width_mm) / step_mm),
        np.floor(min(u_hi, u_mm) / step_mm) + 1,
    )
    es = np.arange(
        np.ceil(max(e_lo, elevation_mm - robot.frame_height_mm) / step_mm),
        np.floor(min(e_hi, elevation_mm) / step_mm) + 1,
    )
    origins = np.stack(np.meshgrid(us * step_mm, es * step_mm), axis=-1).reshape(-1, 2)
    reaches = feasible_in_frame(robot, np.array([u_mm, elevation_mm]) - origins)
    kept: Array = origins[reaches]
    return kept


def _target_words(tube: int, elevation_mm: float, across_mm: float) -> str:
    side = f" {across_mm:+.0f} mm across" if abs(across_mm) >= 0.5 else ""
    return f"tube {tube}{side} at {elevation_words(elevation_mm)}"


def _station_words(station: Array, changed: tuple[bool, bool] = (True, True)) -> str:
    parts = [
        f"{name} = {value:.0f}"
        for name, value, keep in zip(
            ("frame_origin_u_mm", "frame_origin_elevation_mm"), station, changed, strict=True
        )
        if keep
    ]
    return " and ".join(parts)


def reach_problem(
    plant: Plant,
    robot: RobotConfig,
    wall: str,
    tube: int,
    elevation_mm: float,
    across_mm: float = 0.0,
) -> str | None:
    """None when the platform can hold still at the point at the current station; else
    words saying how far off it is and where the frame would have to stand, e.g.
    'tube 140 at EL 32.500 m is 2.9 m right of this station's reach: a station with
    frame_origin_u_mm = 7400 reaches it'.

    An unknown wall, a tube off the wall or an elevation off the wall raise InputError.
    """
    target = plant.wall(wall)
    values = (("tube", tube), ("elevation_mm", elevation_mm), ("across_mm", across_mm))
    for name, value in values:
        if np.ndim(value) != 0:
            raise InputError(f"one target at a time: got shape {np.shape(value)}", field=name)
    number = int(as_tube_numbers(tube, "tube"))
    across = float(as_finite(across_mm, "across_mm"))
    u = float(target.tube_axis_u_mm(number)) + across
    elevation = float(as_finite(elevation_mm, "elevation_mm"))
    target.check_elevation(np.array(elevation))
    what = _target_words(number, elevation, across)
    station = plant.station
    here = np.array([station.frame_origin_u_mm, station.frame_origin_elevation_mm])
    candidates = stations_reaching(robot, target, u, elevation)
    if target.name != station.wall:
        moved = f"{what} is on the {target.name} wall; the frame stands on the {station.wall} wall"
        if not len(candidates):
            return f"{moved}, and no station on the {target.name} wall reaches it"
        # Put the target as near the robot's home as the wall allows: mid-reach, not at an edge.
        in_frame = np.array([u, elevation]) - candidates
        best = candidates[np.argmin(np.hypot(*(in_frame - robot.home_mm).T))]
        return (
            f"{moved}: a station on the {target.name} wall with {_station_words(best)} reaches it"
        )
    x, y = u - here[0], elevation - here[1]
    problems = pose_problems(robot, x, y)
    if not problems:
        return None
    inside = 0 < x < robot.frame_width_mm and 0 < y < robot.frame_height_mm
    why = f" ({problems[0]})" if inside else ""
    if not len(candidates):
        return (
            f"{what} is out of reach at this station{why}, and no station that keeps the frame "
            f"on the {target.name} wall reaches it"
        )
    best = candidates[np.argmin(np.hypot(*(candidates - here).T))]
    move = best - here
    changed = (bool(abs(move[0]) >= 0.5), bool(abs(move[1]) >= 0.5))
    offsets = []
    if changed[0]:
        offsets.append(f"{distance_words(abs(move[0]))} {'right' if move[0] > 0 else 'left'}")
    if changed[1]:
        offsets.append(f"{distance_words(abs(move[1]))} {'above' if move[1] > 0 else 'below'}")
    off = " and ".join(offsets) + (" of" if not changed[1] else "")
    station_words = _station_words(best, changed)
    return f"{what} is {off} this station's reach{why}: a station with {station_words} reaches it"


# --- stations for a whole wall ---------------------------------------------------------


@dataclass(frozen=True)
class _ReachMap:
    """The frame's feasible area on a grid, as the station search uses it.

    ``inner`` (ny, nx): cells whose centre and eight neighbours are feasible (membership
    by cell is then safe for any point in the cell); ``centres_mm`` (K, 2): those cells'
    centres; ``depth`` (ny, nx): how many cells deep inside the feasible area a cell lies
    (0 outside it); ``differences`` (2 ny + 1, 2 nx + 1): offsets between two points that one
    frame position can both reach, generously (a feasible map grown by a cell, the offsets
    grown by another), so that a pair it calls incompatible truly is.
    """

    cell_mm: tuple[float, float]
    inner: NDArray[np.bool_]
    depth: NDArray[np.int64]
    centres_mm: Array
    differences: NDArray[np.bool_]


def _neighbourhoods(mask: NDArray[np.bool_]) -> list[NDArray[np.bool_]]:
    """The mask shifted by each of the 3 x 3 offsets; beyond the grid is False."""
    padded = np.pad(mask, 1)
    ny, nx = mask.shape
    return [padded[dy : dy + ny, dx : dx + nx] for dy in range(3) for dx in range(3)]


def _grow(mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
    grown: NDArray[np.bool_] = np.logical_or.reduce(_neighbourhoods(mask))
    return grown


def _shrink(mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
    shrunk: NDArray[np.bool_] = np.logical_and.reduce(_neighbourhoods(mask))
    return shrunk


@functools.lru_cache(maxsize=8)
def _reach_map(robot: RobotConfig, resolution_mm: float) -> _ReachMap:
    area = workspace_map(robot, resolution_mm)
    ny, nx = area.feasible.shape
    cell = (robot.frame_width_mm / nx, robot.frame_height_mm / ny)
    inner = _shrink(area.feasible)
    depth = np.zeros(area.feasible.shape, dtype=np.int64)
    layer = area.feasible.copy()
    while layer.any():  # peel the area one ring of cells at a time
        depth += layer
        layer = _shrink(layer)
    iy, ix = np.nonzero(inner)
    centres = np.stack([area.x_mm[ix], area.y_mm[iy]], axis=-1)
    # Autocorrelation of the grown map: offset (t, s) is possible when some cell and the
    # cell (t, s) away are both feasible. Centred, offset 0 at (ny, nx).
    generous = _grow(area.feasible).astype(np.float64)
    shape = (2 * ny + 1, 2 * nx + 1)
    spectrum = np.fft.rfft2(generous, shape)
    overlap = np.fft.irfft2(spectrum * np.conj(spectrum), shape)
    differences = _grow(np.fft.fftshift(overlap > 0.5))
    return _ReachMap(cell, inner, depth, centres, differences)


def _in_reach(reach: _ReachMap, p_mm: Array) -> NDArray[np.bool_]:
    """True where frame points p (..., 2) lie in an inner cell of the feasible map."""
    iy, ix, inside = _cells(reach, p_mm)
    found: NDArray[np.bool_] = inside & reach.inner[iy, ix]
    return found


def _cells(reach: _ReachMap, p_mm: Array) -> tuple[IntArray, IntArray, NDArray[np.bool_]]:
    """Row and column of the map cell of each frame point p (..., 2), and whether it has one."""
    ny, nx = reach.inner.shape
    ix = np.floor(p_mm[..., 0] / reach.cell_mm[0]).astype(np.int64)
    iy = np.floor(p_mm[..., 1] / reach.cell_mm[1]).astype(np.int64)
    inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
    return np.clip(iy, 0, ny - 1), np.clip(ix, 0, nx - 1), inside


def _deepest(
    reach: _ReachMap, candidates: Array, covers: NDArray[np.bool_], pending: Array, best: int
) -> int:
    """Of the candidates reaching every defect that ``best`` reaches, the one keeping them
    deepest inside the feasible area: the greedy's winner has its anchor at the area's
    edge, where the tensions are at their limits and a survey's tolerance has no room."""
    same = np.flatnonzero(covers[:, covers[best]].all(axis=1))
    rel = pending[covers[best]][None, :, :] - candidates[same][:, None, :]
    iy, ix, inside = _cells(reach, rel)
    depth = np.where(inside, reach.depth[iy, ix], 0).min(axis=1)
    return int(same[np.argmax(depth)])


def _compatible(reach: _ReachMap, offset_mm: Array) -> NDArray[np.bool_]:
    """False where two wall points ``offset_mm`` (..., 2) apart can never share a frame."""
    ny, nx = reach.inner.shape
    s = np.rint(offset_mm[..., 0] / reach.cell_mm[0]).astype(np.int64) + nx
    t = np.rint(offset_mm[..., 1] / reach.cell_mm[1]).astype(np.int64) + ny
    rows, cols = reach.differences.shape
    inside = (s >= 0) & (s < cols) & (t >= 0) & (t < rows)
    possible: NDArray[np.bool_] = (
        inside & reach.differences[np.clip(t, 0, rows - 1), np.clip(s, 0, cols - 1)]
    )
    return possible


@dataclass(frozen=True)
class StationProposal:
    """Frame stations on one wall that reach a list of defects, and which defect goes where.

    ``assignment`` (N,): index into ``stations`` of each defect, -1 where no station that
    keeps the frame on the wall reaches it. ``x_mm``, ``y_mm`` (N,): each defect's frame
    position at its station (NaN where unreached). ``lower_bound``: no set of stations
    reaching the reachable defects can be smaller (pairwise incompatible defects).
    """

    wall: str
    stations: tuple[Station, ...]
    assignment: IntArray
    x_mm: Array
    y_mm: Array
    lower_bound: int

    @property
    def count(self) -> int:
        return len(self.stations)

    @property
    def unreached(self) -> IntArray:
        """Indices of defects no station reaches."""
        found: IntArray = np.flatnonzero(self.assignment < 0)
        return found

    def defects_at(self, station: int) -> IntArray:
        """Indices of the defects assigned to ``stations[station]``."""
        found: IntArray = np.flatnonzero(self.assignment == station)
        return found


_CANDIDATE_PAIRS = 4_000_000  # candidates x defects tested at once: bounds the memory


def propose_stations(
    plant: Plant,
    robot: RobotConfig,
    wall: str,
    tubes: ArrayLike,
    elevations_mm: ArrayLike,
    across_mm: ArrayLike = 0.0,
    resolution_mm: float = 20.0,
) -> StationProposal:
    """Few frame stations on ``wall`` that together reach every defect (tube, elevation).

    Greedy cover: the leftmost (then lowest) defect not yet reached anchors the next
    station; of the frame positions that reach it and keep the frame on the wall (the
    plant's current station among them), the one reaching most of the others wins, ties
    to the current station, then to the one further right; a new station is then moved,
    among the positions reaching the same defects, to keep them deepest inside the
    feasible area. Membership is tested on the
    feasible map of the frame, computed once per robot and resolution; every assignment
    is then checked exactly (``feasible_in_frame``).
    ``lower_bound`` counts a maximal set of defects no two of which one frame can reach.
    """
    target = plant.wall(wall)
    tube_numbers = as_tube_numbers(tubes, "tubes")
    elevation = as_finite(elevations_mm, "elevations_mm")
    across = as_finite(across_mm, "across_mm")
    tube_numbers, elevation, across = (
        np.ravel(a)
        for a in np.broadcast_arrays(
            *broadcast_named(tubes=tube_numbers, elevations_mm=elevation, across_mm=across)
        )
    )
    count = tube_numbers.size
    if count == 0 or count > MAX_DEFECTS:
        raise InputError(f"give 1..{MAX_DEFECTS} defects, got {count}", field="tubes")
    u = target.tube_axis_u_mm(tube_numbers, "tubes") + across
    target.check_elevation(elevation, "elevations_mm")
    defects = np.stack([u, elevation], axis=-1)
    reach = _reach_map(robot, float(resolution_mm))
    u_lo, u_hi, e_lo, e_hi = _origin_range(target, robot)

    assignment = np.full(count, -1, dtype=np.int64)
    position = np.full((count, 2), np.nan)
    open_ = np.ones(count, dtype=bool)
    order = np.lexsort((elevation, u))
    stations: list[Station] = []
    here = np.array([plant.station.frame_origin_u_mm, plant.station.frame_origin_elevation_mm])
    here_fits = (
        plant.station.wall == target.name and u_lo <= here[0] <= u_hi and e_lo <= here[1] <= e_hi
    )
    stride = max(1, int(np.ceil(len(reach.centres_mm) * count / _CANDIDATE_PAIRS)))
    while open_.any():
        anchor = order[open_[order]][0]
        # Whole millimetres, for the operator; membership is tested after the rounding.
        candidates = np.round(defects[anchor] - reach.centres_mm[::stride])
        candidates = candidates[
            (candidates[:, 0] >= u_lo)
            & (candidates[:, 0] <= u_hi)
            & (candidates[:, 1] >= e_lo)
            & (candidates[:, 1] <= e_hi)
        ]
        # Only defects within a frame's size of the anchor can share its station.
        near = np.abs(defects - defects[anchor]) <= (robot.frame_width_mm, robot.frame_height_mm)
        pending = np.flatnonzero(open_ & near.all(axis=1))
        covers = _in_reach(reach, defects[pending][None, :, :] - candidates[:, None, :])
        here_first, fallback = here_fits, False
        if here_first:
            # The current station first, tested exactly: not moving the frame is worth more
            # than the map's resolution, and it wins a tie.
            candidates = np.vstack([here, candidates])
            covers = np.vstack([feasible_in_frame(robot, defects[pending] - here), covers])
        at = np.searchsorted(pending, anchor)
        takes_anchor = covers[:, at]
        if not takes_anchor.any():
            # The map's inner cells miss the thin corners of the feasible area: there, try
            # the origins that reach the anchor exactly, and test the others exactly too.
            candidates = stations_reaching(robot, target, *defects[anchor])
            rel = defects[pending][None, :, :] - candidates[:, None, :]
            covers = feasible_in_frame(robot, rel.reshape(-1, 2)).reshape(rel.shape[:2])
            takes_anchor = covers[:, at]
            here_first, fallback = False, True
        chosen = None
        if takes_anchor.any():
            score = np.where(takes_anchor, covers.sum(axis=1), -1)
            if here_first and score[0] == score.max():
                best = 0
            else:
                best = int(np.lexsort((candidates[:, 0], score))[-1])
            if not (here_first and best == 0) and not fallback:
                best = _deepest(reach, candidates, covers, defects[pending], best)
            origin = candidates[best]
            members = pending[covers[best]]
            exact = feasible_in_frame(robot, defects[members] - origin)
            if exact[members == anchor].all():
                chosen = origin, members[exact]
        if chosen is None:  # no frame position on the wall reaches the anchor
            open_[anchor] = False
            continue
        origin, members = chosen
        assignment[members] = len(stations)
        position[members] = defects[members] - origin
        open_[members] = False
        stations.append(
            Station(
                wall=target.name,
                frame_origin_u_mm=float(origin[0]),
                frame_origin_elevation_mm=float(origin[1]),
            )
        )

    return StationProposal(
        wall=target.name,
        stations=tuple(stations),
        assignment=assignment,
        x_mm=position[:, 0],
        y_mm=position[:, 1],
        lower_bound=_incompatible_count(reach, defects[order][assignment[order] >= 0]),
    )


def _incompatible_count(reach: _ReachMap, defects: Array) -> int:
    """Size of a maximal set of defects (M, 2) no two of which one frame can reach: every
    cover needs a station for each. Greedy in the given order (left to right)."""
    chosen: list[int] = []
    for index in range(len(defects)):
        if not chosen or not _compatible(reach, defects[chosen] - defects[index]).any():
            chosen.append(index)
    return len(chosen)
