"""Every profile kind on the paper's mission, beside toppra and ruckig in the same process.

Run: ``make bench-profiles`` (installs the ``bench`` extra: toppra, ruckig) or
``.venv/bin/python bench/bench_profiles.py``. Prints one table, the one in
``docs/profiles.md``.

Limits: the winches (L2, L3) at 200 mm/s and 133.33 mm/s^2; the sensor speed
and tension limits wide, so they do not bind. The Cartesian kinds
(equal_thirds, trapezoid, s_curve) put the same numbers on the platform
instead (v_max 200 mm/s, a_max 133.33 mm/s^2, j_max 500 mm/s^3), which is what
a planner without cable limits can do; the table says whether the result
keeps the winch limits. time_optimal and toppra work on the cable limits
themselves; ruckig plans the same jerk-limited motion along the path as
s_curve.

Durations of cdpr_core rows are those of the plan (each segment stretched to
whole 1 ms control cycles); toppra and ruckig rows are the sums of their
segment durations. Compute times are medians over repeats: "profile" is the
profile computation for all five segments, "plan" the whole plan_mission
(profiles, sampling at 1 kHz, kinematics, tensions and every check). Peaks are
over the 1 kHz samples of L2 and L3; jerk is the finite difference of cable
acceleration between samples, so a step in acceleration shows as
(step x 1000) mm/s^3.
"""

from __future__ import annotations

import importlib.metadata
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cdpr_core import Mission, RobotConfig, cable_accels_mm_s2, cable_speeds_mm_s, plan_mission
from cdpr_core.jerk_limited import s_curves
from cdpr_core.kinematics import cable_lengths_mm
from cdpr_core.profiles import equal_thirds_params, trapezoid_params
from cdpr_core.topp import time_optimal_profiles

ROOT = Path(__file__).resolve().parent.parent
RATE_HZ = 1000.0
V_MAX, A_MAX, J_MAX = 200.0, 133.33, 500.0
ROBOT = RobotConfig(
    cable_speed_max_mm_s=V_MAX,
    cable_accel_max_mm_s2=A_MAX,
    sensor_speed_max_mm_s=100_000.0,
    tension_min_n=0.0,
    tension_max_n=100_000.0,
    servo_accel_headroom=0.0,  # the same limits as toppra's: the whole winch acceleration
)
CARTESIAN = {"v_max_mm_s": V_MAX, "a_max_mm_s2": A_MAX}
KINDS = {
    "equal_thirds": {"kind": "equal_thirds", **CARTESIAN},
    "trapezoid": {"kind": "trapezoid", **CARTESIAN},
    "s_curve": {"kind": "s_curve", **CARTESIAN, "j_max_mm_s3": J_MAX},
    "time_optimal": {"kind": "time_optimal"},
}


@dataclass
class Row:
    name: str
    duration_s: float
    profile_ms: float | None
    plan_ms: float | None
    speed_mm_s: float
    accel_mm_s2: float
    jerk_mm_s3: float
    note: str = ""

    def line(self) -> str:
        def ms(value: float | None) -> str:
            return f"{value:.3f}" if value is not None else "-"

        within = self.speed_mm_s <= V_MAX * (1 + 1e-6) and self.accel_mm_s2 <= A_MAX * (1 + 1e-6)
        return (
            f"| {self.name} | {self.duration_s:.3f} | {ms(self.profile_ms)} | {ms(self.plan_ms)} "
            f"| {self.speed_mm_s:.3f} | {self.accel_mm_s2:.3f} | {self.jerk_mm_s3:,.0f} "
            f"| {'yes' if within else 'no'} | {self.note} |"
        )


def median_ms(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1000)
    return statistics.median(times)


def paper_points() -> np.ndarray:
    mission = Mission.load(ROOT / "missions" / "paper_example.json")
    return np.array([[w.x_mm, w.y_mm] for w in mission.waypoints])


def mission_for(points: np.ndarray, profile: dict[str, object]) -> Mission:
    return Mission(
        name="bench",
        waypoints=[{"x_mm": float(x), "y_mm": float(y)} for x, y in points],
        profile=profile,
        control_rate_hz=RATE_HZ,
    )


def peaks(speed: np.ndarray, accel: np.ndarray) -> tuple[float, float, float]:
    """Peak |speed|, |accel| and finite-difference |jerk| of L2, L3 samples (N, 2) at RATE_HZ."""
    jerk = np.diff(accel, axis=0) * RATE_HZ
    return float(np.abs(speed).max()), float(np.abs(accel).max()), float(np.abs(jerk).max())


def cdpr_rows(points: np.ndarray) -> list[Row]:
    starts, ends = points[:-1], points[1:]
    length = np.hypot(*(ends - starts).T)
    builders: dict[str, Callable[[], object]] = {
        "equal_thirds": lambda: equal_thirds_params(length, V_MAX),
        "trapezoid": lambda: trapezoid_params(length, V_MAX, A_MAX),
        "s_curve": lambda: s_curves(length, V_MAX, A_MAX, J_MAX),
        "time_optimal": lambda: time_optimal_profiles(ROBOT, starts, ends),
    }
    rows = []
    for kind, profile in KINDS.items():
        mission = mission_for(points, profile)
        plan = plan_mission(mission, ROBOT, raise_on_violation=False)
        plan_ms = median_ms(lambda m=mission: plan_mission(m, ROBOT, raise_on_violation=False), 30)
        profile_ms = median_ms(builders[kind], 200)
        speed, accel, jerk = peaks(plan.cable_speed_mm_s[:, 1:3], plan.cable_accel_mm_s2[:, 1:3])
        rows.append(
            Row(f"cdpr_core {kind}", plan.duration_s, profile_ms, plan_ms, speed, accel, jerk)
        )
    return rows


def reference_row(points: np.ndarray) -> Row:
    """This solver on a grid 160 times finer: the optimum to 1e-5."""
    profiles = time_optimal_profiles(ROBOT, points[:-1], points[1:], stations=16_000)
    return Row(
        "cdpr_core time_optimal, 16000 stations",
        sum(p.duration_s for p in profiles),
        median_ms(
            lambda: time_optimal_profiles(ROBOT, points[:-1], points[1:], stations=16_000), 3
        ),
        None,
        *sampled_peaks(points, [p.evaluate for p in profiles], [p.duration_s for p in profiles]),
        note="reference optimum",
    )


def sampled_peaks(
    points: np.ndarray,
    evaluate: list[Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]],
    durations: list[float],
) -> tuple[float, float, float]:
    """Peaks over 1 kHz samples of path profiles s(t) on each segment, at rest in between."""
    speeds, accels = [np.zeros((1, 2))], [np.zeros((1, 2))]
    for (start, end), fn, duration in zip(
        zip(points[:-1], points[1:], strict=True), evaluate, durations, strict=True
    ):
        n = (end - start) / np.hypot(*(end - start))
        t = np.arange(1, int(np.ceil(duration * RATE_HZ)) + 1) / RATE_HZ
        s, v, a = (np.asarray(x, dtype=np.float64) for x in fn(np.minimum(t, duration)))
        p = start + s[:, None] * n
        speeds.append(cable_speeds_mm_s(ROBOT, p, v[:, None] * n)[:, 1:3])
        accels.append(cable_accels_mm_s2(ROBOT, p, v[:, None] * n, a[:, None] * n)[:, 1:3])
    return peaks(np.concatenate(speeds), np.concatenate(accels))


def ruckig_row(points: np.ndarray) -> Row:
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    lengths = np.hypot(*(points[1:] - points[:-1]).T).tolist()

    def solve() -> list[Trajectory]:
        otg, out = Ruckig(1), []
        for d in lengths:
            inp = InputParameter(1)
            inp.current_position, inp.current_velocity, inp.current_acceleration = (
                [0.0],
                [0.0],
                [0.0],
            )
            inp.target_position, inp.target_velocity, inp.target_acceleration = [d], [0.0], [0.0]
            inp.max_velocity, inp.max_acceleration, inp.max_jerk = [V_MAX], [A_MAX], [J_MAX]
            traj = Trajectory(1)
            if otg.calculate(inp, traj) != Result.Working:
                raise RuntimeError("ruckig refused the segment")
            out.append(traj)
        return out

    trajectories = solve()

    def evaluator(traj: Trajectory) -> Callable[[np.ndarray], tuple[np.ndarray, ...]]:
        def fn(t: np.ndarray) -> tuple[np.ndarray, ...]:
            rows = [traj.at_time(float(ti)) for ti in t]  # ruckig evaluates one time per call
            return tuple(np.array([r[i][0] for r in rows]) for i in range(3))

        return fn

    return Row(
        f"ruckig {importlib.metadata.version('ruckig')} (jerk-limited, along the path)",
        sum(t.duration for t in trajectories),
        median_ms(solve, 200),
        None,
        *sampled_peaks(
            points, [evaluator(t) for t in trajectories], [t.duration for t in trajectories]
        ),
        note="same limits as cdpr_core s_curve",
    )


def toppra_row(points: np.ndarray, gridpoints: int) -> Row:
    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    toppra.setup_logging("WARNING")
    segments = []
    for start, end in zip(points[:-1], points[1:], strict=True):
        d = float(np.hypot(*(end - start)))
        ss = np.linspace(0.0, d, 401)
        lengths = cable_lengths_mm(ROBOT, start + ss[:, None] * (end - start) / d)[:, 1:3]
        segments.append((d, toppra.SplineInterpolator(ss, lengths)))
    vlim = np.array([[-V_MAX, V_MAX]] * 2)
    alim = np.array([[-A_MAX, A_MAX]] * 2)

    def solve() -> list[object]:
        out = []
        for d, path in segments:
            instance = algo.TOPPRA(
                [
                    constraint.JointVelocityConstraint(vlim),
                    constraint.JointAccelerationConstraint(alim),
                ],
                path,
                gridpoints=np.linspace(0.0, d, gridpoints + 1),
                parametrizer="ParametrizeConstAccel",
            )
            out.append(instance.compute_trajectory(0, 0))
        return out

    trajectories = solve()
    speeds, accels = [np.zeros((1, 2))], [np.zeros((1, 2))]
    for traj in trajectories:  # toppra's joints are the cable lengths L2, L3 themselves
        t = np.minimum(
            np.arange(1, int(np.ceil(traj.duration * RATE_HZ)) + 1) / RATE_HZ, traj.duration
        )
        speeds.append(traj(t, 1))
        accels.append(traj(t, 2))
    return Row(
        f"toppra {importlib.metadata.version('toppra')}, {gridpoints} gridpoints",
        sum(t.duration for t in trajectories),
        median_ms(solve, 5),
        None,
        *peaks(np.concatenate(speeds), np.concatenate(accels)),
        note="cable limits on a spline of L2, L3 (s)",
    )


def optional(name: str, make: Callable[[], Row]) -> Row | str:
    try:
        return make()
    except ImportError:
        return f"| {name} | not installed here: `.venv/bin/pip install -e '.[bench]'` |"


def main() -> None:
    points = paper_points()
    rows: list[Row | str] = [*cdpr_rows(points), reference_row(points)]
    rows.append(optional("ruckig", lambda: ruckig_row(points)))
    for grid in (100, 1000):
        rows.append(optional("toppra", lambda g=grid: toppra_row(points, g)))
    print(
        f"paper mission, winches {V_MAX:g} mm/s and {A_MAX:g} mm/s^2, Cartesian kinds at "
        f"v_max {V_MAX:g}, a_max {A_MAX:g}, j_max {J_MAX:g}; samples at {RATE_HZ:g} Hz\n"
    )
    print(
        "| profile | duration s | profile ms | plan ms | peak L2/L3 speed mm/s "
        "| peak accel mm/s^2 | peak jerk mm/s^3 | within winch limits | note |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for row in rows:
        print(row if isinstance(row, str) else row.line())


if __name__ == "__main__":
    main()
