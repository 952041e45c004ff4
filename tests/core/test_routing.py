"""Fastest order: the segment-time matrix agrees with the planner, the order with brute force."""

from __future__ import annotations

import itertools
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from cdpr_core import InputError, Mission, RobotConfig, plan_mission, workspace_map
from cdpr_core.routing import (
    EXACT_LIMIT,
    MAX_FASTEST_DEFECTS,
    SegmentTimes,
    fastest_order,
    reordered_mission,
    segment_times,
)

from ..conftest import MISSIONS

ROBOT = RobotConfig.load(MISSIONS / "robot.json")
PROFILES: dict[str, dict[str, Any]] = {
    "trapezoid": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 200},
    "equal_thirds": {"kind": "equal_thirds", "v_max_mm_s": 100, "a_max_mm_s2": 400},
    "s_curve": {"kind": "s_curve", "v_max_mm_s": 200, "a_max_mm_s2": 200, "j_max_mm_s3": 800},
    "time_optimal": {"kind": "time_optimal"},
}
_MAP = workspace_map(ROBOT, 25.0)
_ROWS, _COLS = np.nonzero(_MAP.feasible)


def feasible_points(n: int, seed: int) -> np.ndarray:
    """n distinct points where the default robot can hold still, (n, 2) mm."""
    pick = np.random.default_rng(seed).choice(_ROWS.size, n, replace=False)
    return np.stack([_MAP.x_mm[_COLS[pick]], _MAP.y_mm[_ROWS[pick]]], axis=1)


def mission_of(points: np.ndarray, kind: str = "trapezoid", dwell_s: float = 0.0) -> Mission:
    return Mission(
        name="route",
        waypoints=[
            {"x_mm": float(x), "y_mm": float(y), "dwell_s": dwell_s * (k % 3), "label": f"d{k}"}
            for k, (x, y) in enumerate(points)
        ],
        profile=PROFILES[kind],
    )


def brute_force_s(times: SegmentTimes, closed: bool) -> float:
    """The best plan duration over every order of waypoints 1.. (all distinct here).
    A move that fails the screening is not a way to go (the router weighs it as such),
    so an order using one only wins when every order does."""
    n = times.stop_of.size
    tail = [0] if closed else []
    orders = [[0, *perm, *tail] for perm in itertools.permutations(range(1, n))]
    fewest = min(len(times.screened_out(o)) for o in orders)
    return min(times.route_time_s(o) for o in orders if len(times.screened_out(o)) == fewest)


# --- the matrix


@pytest.mark.parametrize("kind", sorted(PROFILES))
def test_matrix_along_the_given_order_is_the_plan_duration(kind: str) -> None:
    mission = mission_of(feasible_points(9, seed=3), kind, dwell_s=0.7)
    plan = plan_mission(mission, ROBOT, raise_on_violation=False)
    times = segment_times(mission, ROBOT)
    # Both count whole control cycles the same way: equal to rounding of the sum, 1e-9 s.
    assert times.route_time_s(range(9)) == pytest.approx(plan.duration_s, abs=1e-9)
    assert times.route_cycles(range(9)) == plan.t_s.size - 1


def test_matrix_merges_repeated_points_as_the_planner_does(paper_mission: Mission) -> None:
    # The paper's loop ends on its start, and a double click repeats a point with a dwell.
    waypoints = list(paper_mission.waypoints)
    waypoints.insert(3, waypoints[2].model_copy(update={"dwell_s": 1.5}))
    mission = paper_mission.model_copy(update={"waypoints": waypoints})
    times = segment_times(mission, ROBOT)
    assert times.points_mm.shape[0] == len(waypoints) - 2
    plan = plan_mission(mission, ROBOT)
    assert times.route_time_s(range(len(waypoints))) == pytest.approx(plan.duration_s, abs=1e-9)


def test_each_pair_timed_once_agrees_with_both_directions() -> None:
    mission = mission_of(feasible_points(7, seed=11), "time_optimal")
    once = segment_times(mission, ROBOT)
    both = segment_times(mission, ROBOT, both_ways=True, chunk=5)  # small batches as well
    np.testing.assert_array_equal(once.move_cycles, both.move_cycles)
    np.testing.assert_array_equal(once.feasible, both.feasible)


def test_times_reported_are_the_plans_where_a_move_depends_on_its_batch() -> None:
    # 1815,105 -> 1815,665 crosses poses the platform cannot hold still in: topp tightens
    # its tensions by a factor set by the shortest move solved with it, so the matrix
    # (timed in its own batch) and the plan differ; the reported times are the plan's.
    points = np.array([[1815, 105], [1815, 665], [1865, 105], [1815, 625]], dtype=np.float64)
    mission = mission_of(points, "time_optimal")
    times = segment_times(mission, ROBOT)
    plan = plan_mission(mission, ROBOT, raise_on_violation=False)
    assert times.route_time_s(range(4)) != pytest.approx(plan.duration_s, abs=1e-9)
    result = fastest_order(mission, ROBOT, times=times)
    assert result.given_time_s == pytest.approx(plan.duration_s, abs=1e-9)
    again = plan_mission(reordered_mission(mission, result.order), ROBOT, raise_on_violation=False)
    assert result.time_s == pytest.approx(again.duration_s, abs=1e-9)


def test_progress_of_the_matrix_and_the_order_rises_to_one() -> None:
    seen: list[float] = []
    fastest_order(mission_of(feasible_points(14, seed=5)), ROBOT, progress=seen.append)
    assert seen and seen[-1] == 1.0
    assert all(0 <= a <= b <= 1 for a, b in itertools.pairwise(seen))


# --- the order


@pytest.mark.parametrize("closed", [False, True])
@pytest.mark.parametrize("n", range(2, 8))
def test_exact_order_matches_brute_force(n: int, closed: bool) -> None:
    mission = mission_of(feasible_points(n + 1, seed=n), dwell_s=0.3)
    times = segment_times(mission, ROBOT)
    result = fastest_order(mission, ROBOT, closed=closed, times=times)
    assert result.method == "exact"
    assert result.time_s == pytest.approx(brute_force_s(times, closed), abs=1e-9)
    assert result.lower_bound_s == result.time_s and result.gap_s == 0.0
    assert result.exact_limit == EXACT_LIMIT


@settings(max_examples=25)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 6), closed=st.booleans())
@example(seed=292, n=5, closed=False)  # the unscreened optimum takes a move that fails screening
def test_exact_order_matches_brute_force_on_random_sets(seed: int, n: int, closed: bool) -> None:
    mission = mission_of(feasible_points(n + 1, seed=seed))
    times = segment_times(mission, ROBOT)
    result = fastest_order(mission, ROBOT, closed=closed, times=times)
    assert result.time_s == pytest.approx(brute_force_s(times, closed), abs=1e-9)
    assert result.time_s <= result.given_time_s
    assert result.order[0] == 0


@pytest.mark.parametrize("closed", [False, True])
@pytest.mark.parametrize("seed", range(3))
def test_local_search_brackets_the_optimum(seed: int, closed: bool) -> None:
    mission = mission_of(feasible_points(8, seed=100 + seed))
    times = segment_times(mission, ROBOT)
    optimum = brute_force_s(times, closed=closed)
    result = fastest_order(
        mission, ROBOT, closed=closed, times=times, exact_limit=0, time_budget_s=0.3
    )
    assert result.method == "local search"
    assert result.lower_bound_s <= optimum + 1e-9 <= result.time_s + 2e-9
    assert result.gap_s == pytest.approx(result.time_s - result.lower_bound_s)
    assert result.time_s == pytest.approx(optimum, abs=1e-9)  # 7 defects: it finds it


def test_closed_route_returns_to_the_start_and_costs_the_return() -> None:
    mission = mission_of(feasible_points(7, seed=21))
    times = segment_times(mission, ROBOT)
    open_route = fastest_order(mission, ROBOT, times=times)
    loop = fastest_order(mission, ROBOT, closed=True, times=times)
    assert loop.order[0] == 0 and loop.order[-1] == 0 and len(loop.order) == 8
    assert open_route.order[-1] != 0 and len(open_route.order) == 7
    assert loop.time_s >= open_route.time_s
    assert loop.given_time_s == pytest.approx(times.route_time_s([*range(7), 0]))
    # The loop's return is its own last move, and the closed mission plans in that time.
    plan = plan_mission(reordered_mission(mission, loop.order), ROBOT)
    assert plan.duration_s == pytest.approx(loop.time_s, abs=1e-9)
    assert plan.waypoints[-1].dwell_s == 0.0


def test_a_loop_written_back_to_the_start_closes_on_that_waypoint(paper_mission: Mission) -> None:
    result = fastest_order(paper_mission, ROBOT, closed=True)
    assert result.order[0] == 0 and result.order[-1] == 5  # "back at start" stays last
    assert sorted(result.order) == list(range(6))


@pytest.mark.parametrize("kind", ["trapezoid", "time_optimal"])
@pytest.mark.parametrize("n", [6, 14])
def test_reordered_mission_keeps_start_labels_dwells_and_plans_feasibly(kind: str, n: int) -> None:
    mission = mission_of(feasible_points(n + 1, seed=40 + n), kind, dwell_s=0.5)
    result = fastest_order(mission, ROBOT, time_budget_s=0.3)
    assert result.method == ("exact" if n <= EXACT_LIMIT else "local search")
    assert result.order[0] == 0 and sorted(result.order) == list(range(n + 1))
    reordered = reordered_mission(mission, result.order)
    assert reordered.waypoints[0] == mission.waypoints[0]
    assert reordered.waypoints == [mission.waypoints[i] for i in result.order]
    assert reordered.profile == mission.profile
    plan = plan_mission(reordered, ROBOT)  # raises if infeasible
    assert plan.duration_s == pytest.approx(result.time_s, abs=1e-9)
    assert result.time_saved_s == pytest.approx(result.given_time_s - result.time_s)
    assert result.given_time_s == pytest.approx(plan_mission(mission, ROBOT).duration_s)
    assert result.time_s <= result.nearest_neighbour_time_s + 1e-9
    assert result.lower_bound_s <= result.time_s and 0 <= result.gap_fraction < 0.1
    assert result.screened_out == []


def test_a_move_that_fails_the_screening_is_avoided() -> None:
    mission = mission_of(feasible_points(6, seed=8))
    times = segment_times(mission, ROBOT)
    best = fastest_order(mission, ROBOT, times=times)
    first = best.order[1]
    banned = times.feasible.copy()
    banned[0, times.stop_of[first]] = False
    result = fastest_order(mission, ROBOT, times=replace(times, feasible=banned))
    assert result.order[1] != first and result.screened_out == []
    assert result.time_s >= best.time_s


def test_too_many_defects_are_refused_naming_the_limit() -> None:
    points = np.column_stack(
        [np.linspace(300, 1700, MAX_FASTEST_DEFECTS + 2), np.full(MAX_FASTEST_DEFECTS + 2, 900.0)]
    )
    with pytest.raises(InputError, match=f"at most {MAX_FASTEST_DEFECTS} defects") as err:
        fastest_order(mission_of(points), ROBOT)
    assert err.value.field == "waypoints"


def test_a_bad_time_budget_or_order_is_refused() -> None:
    mission = mission_of(feasible_points(4, seed=1))
    with pytest.raises(InputError, match="seconds"):
        fastest_order(mission, ROBOT, time_budget_s=float("nan"))
    with pytest.raises(InputError, match="0 to 16") as err:
        fastest_order(mission, ROBOT, exact_limit=17)
    assert err.value.field == "exact_limit"
    for order in ([1, 0, 2, 3], [0, 1, 2], [0, 1, 2, 3, 1]):
        with pytest.raises(InputError):
            reordered_mission(mission, order)


def test_a_single_waypoint_or_a_single_defect_has_one_order() -> None:
    alone = fastest_order(mission_of(feasible_points(1, seed=2)), ROBOT)
    assert alone.order == [0] and alone.time_s == 0.0
    pair = fastest_order(mission_of(feasible_points(2, seed=2)), ROBOT, closed=True)
    assert pair.order == [0, 1, 0] and pair.time_saved_s == 0.0
