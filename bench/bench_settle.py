"""Sway and settle: the paper's mission with a 2 s dwell at each of its five stops.

Run: ``.venv/bin/python bench/bench_settle.py`` (about a minute on 2 cores). Prints the
tables of ``docs/settle.md``.

For the default robot (``missions/robot.json``: 2 mm steel rope, 0.141 mm/px, 5 ms) and
the compliant installation (``missions/robot_compliant.json``: 4 mm polyester rope, a
3000 x 2000 mm frame, 0.047 mm/px, 20 ms; the paper's path moved by (+500, +250) mm into
the middle of that frame), every profile kind with and without input shaping, each run
twice on the simulated drive with the platform swaying (``SimulatorConfig(sway=True)``):

- ungated: the plan as planned, a picture taken at each arrival; its blur is the path
  of the simulator's TRUE pose over that exposure, in pixels;
- gated: at each stop the drive holds while ``app.runs.settle_gate.settle_gate`` on the
  string pots' last (half the lowest period + one exposure) says the platform is moving,
  checking every 5 ms; the picture starts when it says sharp, and the platform leaves
  when both the dwell and the picture are done. Its blur is again from the TRUE pose.

Columns: plan s (the plan's duration); settle s per stop, predicted by the plan
(``cdpr_core.settle``) and simulated (arrival to the gated picture); blurred ungated
(pictures over max_blur_px at arrival, and the worst); blurred gated; last sharp s, the
time from the mission's start to the end of the last stop's sharp picture, predicted and
simulated with gating.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app.drive import SimulatedDrive, SimulatorConfig  # noqa: E402
from app.runs.settle_gate import settle_gate, window_blur_px  # noqa: E402
from cdpr_core import Mission, Plan, PlanningError, RobotConfig, plan_mission  # noqa: E402
from cdpr_core.settle import predict_settle  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
GATE_STEP_CYCLES = 5
SETTLE_TIMEOUT_S = 15.0
PROFILES: dict[str, dict[str, object]] = {
    "equal_thirds": {"kind": "equal_thirds", "v_max_mm_s": 200, "a_max_mm_s2": 200},
    "trapezoid": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 200},
    "s_curve": {"kind": "s_curve", "v_max_mm_s": 200, "a_max_mm_s2": 200, "j_max_mm_s3": 1000},
    "time_optimal": {"kind": "time_optimal"},
}
SHAPINGS = (None, "zv", "zvd")
SWAY = SimulatorConfig(sway=True)


def paper_mission(offset_mm: tuple[float, float], profile: dict[str, object]) -> Mission:
    raw = Mission.load(ROOT / "missions" / "paper_example.json").model_dump(exclude_none=True)
    for index, waypoint in enumerate(raw["waypoints"]):
        waypoint["x_mm"] += offset_mm[0]
        waypoint["y_mm"] += offset_mm[1]
        waypoint["dwell_s"] = 2.0 if index else 0.0
        waypoint["label"] = f"stop {index}" if index else "start"
    raw["profile"] = profile
    return Mission.model_validate(raw)


class DriveFaultedError(Exception):
    """The simulated drive stopped on a fault; the message is its words."""


@dataclass
class Run:
    settle_s: list[float]
    blur_at_arrival_px: list[float]
    capture_blur_px: list[float]
    last_sharp_s: float


def _ready(
    robot: RobotConfig, plan: Plan, config: SimulatorConfig
) -> tuple[SimulatedDrive, RobotConfig]:
    start = plan.position_mm[0]
    here = robot.model_copy(update={"home_x_mm": float(start[0]), "home_y_mm": float(start[1])})
    drive = SimulatedDrive(here, config, plan.control_rate_hz)
    drive.enable()
    drive.home()
    return drive, here


class Recorder:
    """The drive's traces joined, on the mission's clock (0 at the first setpoint)."""

    def __init__(self, drive: SimulatedDrive) -> None:
        self.drive = drive
        self.t0 = drive.telemetry().t_s
        self.t: list[np.ndarray] = []
        self.pots: list[np.ndarray] = []
        self.true: list[np.ndarray] = []

    def stream_and_run(self, setpoints: np.ndarray) -> None:
        self.drive.stream_setpoints(setpoints)
        trace = self.drive.sync(setpoints.shape[0])
        for event in trace.events:
            if event.kind == "fault":
                raise DriveFaultedError(event.message)
        self.t.append(trace.t_s - self.t0 - 1 / self.drive.control_rate_hz)
        self.pots.append(trace.position_mm)
        assert trace.true_mm is not None
        self.true.append(trace.true_mm)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.concatenate(self.t), np.concatenate(self.pots), np.concatenate(self.true)

    def recent(self, samples: int) -> tuple[np.ndarray, np.ndarray]:
        t, pots = [], []
        got = 0
        for ti, pi in zip(reversed(self.t), reversed(self.pots), strict=True):
            t.append(ti)
            pots.append(pi)
            got += ti.size
            if got >= samples:
                break
        return np.concatenate(t[::-1])[-samples:], np.concatenate(pots[::-1])[-samples:]


def simulate(robot: RobotConfig, plan: Plan, gated: bool, config: SimulatorConfig) -> Run:
    drive, here = _ready(robot, plan, config)
    camera, rate = here.camera, plan.control_rate_hz
    rec = Recorder(drive)
    prediction = predict_settle(plan)
    setpoints = plan.setpoints_mm
    rec.stream_and_run(setpoints[:1])
    settle, captures, captures_at = [], [], []
    arrivals_mission_s: list[float] = []
    next_sample = 1
    for k, segment in enumerate(plan.segments):
        rec.stream_and_run(setpoints[next_sample : segment.last_sample + 1])
        arrival_s = float(rec.t[-1][-1])
        arrivals_mission_s.append(arrival_s)
        departure = int(plan.departure_sample[k + 1])
        dwell_cycles = departure - segment.last_sample
        hold = setpoints[segment.last_sample][None, :]
        if gated:
            period_s = 1 / prediction.frequency_hz[k, 0]
            history = int(math.ceil((period_s / 2 + camera.exposure_s) * rate)) + 1
            waited = 0
            while waited < SETTLE_TIMEOUT_S * rate:
                t_hist, pots_hist = rec.recent(history)
                if settle_gate(t_hist, pots_hist, camera).sharp:
                    break
                rec.stream_and_run(np.repeat(hold, GATE_STEP_CYCLES, 0))
                waited += GATE_STEP_CYCLES
            capture_s = float(rec.t[-1][-1])
            exposure_cycles = int(math.ceil(camera.exposure_s * rate))
            remaining = max(dwell_cycles - waited, exposure_cycles)
        else:
            capture_s = arrival_s
            remaining = dwell_cycles
        if remaining > 0:
            rec.stream_and_run(np.repeat(hold, remaining, 0))
        settle.append(capture_s - arrival_s)
        captures_at.append(capture_s)
        next_sample = departure + 1
    drive.end_stream()
    t, _, true = rec.arrays()
    blur = window_blur_px(t, true, camera)
    index = np.searchsorted(t, np.array(captures_at) - 1e-9)
    captures = blur[index].tolist()
    at_arrival = blur[np.searchsorted(t, np.array(arrivals_mission_s) - 1e-9)].tolist()
    last_sharp = captures_at[-1] + camera.exposure_s
    return Run(settle, at_arrival, captures, last_sharp)


def main() -> None:
    robots = [
        ("default (steel, 5 ms, 0.141 mm/px)", "robot.json", (0.0, 0.0)),
        ("compliant (polyester, 20 ms, 0.047 mm/px)", "robot_compliant.json", (500.0, 250.0)),
    ]
    started = time.perf_counter()
    worst_error = []
    for title, file, offset in robots:
        robot = RobotConfig.load(ROOT / "missions" / file)
        limit = robot.camera.max_blur_px
        print(f"\n### {title}\n")
        header = (
            "| profile | shaping | plan s | settle s per stop, predicted | settle s per stop, "
            "simulated | blurred ungated (worst px) | blurred gated | last sharp s, "
            "predicted / simulated |"
        )
        rows = []
        freqs = None
        for name, profile in PROFILES.items():
            for shaping in SHAPINGS:
                spec = dict(profile) if shaping is None else {**profile, "shaping": shaping}
                try:
                    plan = plan_mission(paper_mission(offset, spec), robot)
                except PlanningError as exc:
                    first = exc.violations[0]
                    rows.append(
                        f"| {name} | {shaping or '-'} | infeasible: {first.quantity} "
                        f"{first.value:.2f} over {first.limit:g} | | | | | |"
                    )
                    continue
                prediction = predict_settle(plan)
                freqs = prediction.frequency_hz[:, 0]
                try:
                    ungated = simulate(robot, plan, False, SWAY)
                    gated = simulate(robot, plan, True, SWAY)
                except DriveFaultedError as exc:
                    words = str(exc).split(":")[0]
                    rows.append(
                        f"| {name} | {shaping or '-'} | {plan.duration_s:.2f} | "
                        + " ".join(f"{v:.2f}" for v in prediction.settle_s)
                        + f" | drive fault: {words} | | | |"
                    )
                    continue
                blurred = sum(b > limit for b in ungated.blur_at_arrival_px)
                blurred_gated = sum(b > limit for b in gated.capture_blur_px)
                predicted = prediction.settle_s
                for p, s in zip(predicted, gated.settle_s, strict=True):
                    if max(p, s) > 0.1:
                        worst_error.append((abs(p - s) / s if s else math.inf, name, shaping, p, s))
                last_pred = prediction.time_to_last_sharp_s or math.nan
                rows.append(
                    f"| {name} | {shaping or '-'} | {plan.duration_s:.2f} | "
                    + " ".join(f"{v:.2f}" for v in predicted)
                    + " | "
                    + " ".join(f"{v:.2f}" for v in gated.settle_s)
                    + f" | {blurred} of 5 ({max(ungated.blur_at_arrival_px):.2f}) | "
                    f"{blurred_gated} of 5 | {last_pred:.2f} / {gated.last_sharp_s:.2f} |"
                )
        modes_hz = " ".join(f"{f:.1f}" for f in freqs) if freqs is not None else "?"
        print(f"max_blur_px {limit:g}; lowest mode at the five stops {modes_hz} Hz\n")
        print(header)
        print("|" + "---|" * 8)
        for row in rows:
            print(row)
    print("\nPredicted vs simulated settle where either is over 0.1 s:")
    for error, name, shaping, p, s in sorted(worst_error, reverse=True)[:8]:
        print(f"  {name} {shaping or '-'}: predicted {p:.2f} s, simulated {s:.2f} s, {error:.0%}")
    within = sum(e <= 0.2 for e, *_ in worst_error)
    print(f"  within 20 %: {within} of {len(worst_error)}")
    print(f"\n({time.perf_counter() - started:.0f} s)")


if __name__ == "__main__":
    main()
