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
- gated: the console's own path. The plan is dispatched (app/runs/dispatcher.py, simulated
  clock, a real SQLite run store) with the camera (app/runs/captures.py): at each arrival a
  settle watch (app/runs/settle_watch.py) runs the settle gate on the string pots' history
  and opens the exposure at the first still cycle, or at the dwell's last exposure,
  flagged not settled. settle_s, the flag and the picture's blur (from the TRUE pose over
  the exposure, as the camera renders it) are read back from the run's report.

Columns: plan s (the plan's duration); settle s per stop, predicted by the plan
(``cdpr_core.settle``) and simulated (arrival to the gated picture, the report's
settle_s); blurred ungated (pictures over max_blur_px at arrival, and the worst); blurred
gated (and not settled by the dwell's end); last sharp s, the time from the mission's start
to the end of the last stop's sharp picture, predicted and simulated with gating.
"""

from __future__ import annotations

import math
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app.camera import WallScene  # noqa: E402
from app.camera.worker import RenderWorker  # noqa: E402
from app.drive import SimulatedDrive, SimulatorConfig  # noqa: E402
from app.runs import Dispatcher, RunStore  # noqa: E402
from app.runs.captures import CaptureJobs  # noqa: E402
from app.runs.settle_gate import window_blur_px  # noqa: E402
from cdpr_core import Mission, Plan, PlanningError, Plant, RobotConfig, plan_mission  # noqa: E402
from cdpr_core.settle import predict_settle  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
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
    unsettled: int = 0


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


def simulate(robot: RobotConfig, plan: Plan, config: SimulatorConfig) -> Run:
    """Ungated: the plan as planned, a picture at each arrival (its blur from the true pose)."""
    drive, here = _ready(robot, plan, config)
    camera = here.camera
    rec = Recorder(drive)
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


def dispatched(robot: RobotConfig, plan: Plan, worker: RenderWorker, scene: WallScene) -> Run:
    """Gated: the plan run by the dispatcher with the camera, as the console runs it."""
    drive, here = _ready(robot, plan, SWAY)
    with tempfile.TemporaryDirectory() as tmp:
        store = RunStore(Path(tmp) / "runs.sqlite3")
        cameras = CaptureJobs(store, scene, worker, Path(tmp))
        dispatcher = Dispatcher(drive, store, robot, clock="simulated", cameras=cameras)
        try:
            run_id = dispatcher.dispatch(plan).run_id
            while dispatcher.current_run() is not None:
                dispatcher.tick()
            cameras.wait_idle(120)
            report = dispatcher.report(run_id)
        finally:
            dispatcher.stop()
            cameras.close(stop_worker=False)
            store.close()
    if report["run"]["state"] != "completed":
        raise DriveFaultedError(str(report["run"]["reason"]).removeprefix("drive fault "))
    defects = report["defects"]
    settle = [float(d["settle_s"]) for d in defects]
    blur = [float(d["capture"]["blur_px"]) for d in defects]
    unsettled = sum(d["settled"] is False for d in defects)
    last = defects[-1]
    last_sharp = float(last["t_s"]) + float(last["settle_s"]) + here.camera.exposure_s
    return Run(settle, [], blur, last_sharp, unsettled)


def watch_cost_ms() -> tuple[float, float]:
    """Median and worst time of one settle-watch verdict on a 200-cycle sync (the realtime
    loop's share), over a 30 s dwell at 1 kHz where the platform never stills."""
    from dataclasses import replace

    from app.runs.settle_watch import SettleWatch

    robot = RobotConfig.load(ROOT / "missions" / "robot.json")
    plan = plan_mission(paper_mission((0.0, 0.0), PROFILES["trapezoid"]), robot)
    drive, _ = _ready(robot, plan, SWAY)
    defect = {"waypoint": 1, "label": "x", "dwell_s": 30.0, "lowest_mode_hz": 8.5}
    first = drive.sync(200)
    watch = SettleWatch("bench", defect, robot.camera, float(first.t_s[0]), use_model=False)
    times = []
    for _ in range(150):
        trace = drive.sync(200)
        sway = np.sin(2 * np.pi * 8.5 * trace.t_s)[:, None] * np.array([[0.0, 1.0]])
        trace = replace(trace, position_mm=trace.position_mm + sway)
        t0 = time.perf_counter()
        watch.feed(trace)
        times.append(time.perf_counter() - t0)
    return float(np.median(times)) * 1000, float(np.max(times)) * 1000


def main() -> None:
    robots = [
        ("default (steel, 5 ms, 0.141 mm/px)", "robot.json", (0.0, 0.0)),
        ("compliant (polyester, 20 ms, 0.047 mm/px)", "robot_compliant.json", (500.0, 250.0)),
    ]
    started = time.perf_counter()
    worst_error: list[tuple[float, str, str | None, float, float, float]] = []
    floor_error: list[tuple[float, str, str | None, float, float, float]] = []
    scene = WallScene.load(
        Plant.load(ROOT / "missions" / "plant.json"), ROOT / "missions" / "wall_defects.json"
    )
    for title, file, offset in robots:
        robot = RobotConfig.load(ROOT / "missions" / file)
        limit = robot.camera.max_blur_px
        worker = RenderWorker(scene, robot.camera, Path(tempfile.mkdtemp()))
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
                    ungated = simulate(robot, plan, SWAY)
                    gated = dispatched(robot, plan, worker, scene)
                except DriveFaultedError as exc:
                    words = str(exc).split(" (setpoint")[0].split(": the ")[0]
                    rows.append(
                        f"| {name} | {shaping or '-'} | {plan.duration_s:.2f} | "
                        + " ".join(f"{v:.2f}" for v in prediction.settle_s)
                        + f" | drive fault: {words} | | | |"
                    )
                    continue
                blurred = sum(b > limit for b in ungated.blur_at_arrival_px)
                blurred_gated = sum(b > limit for b in gated.capture_blur_px)
                predicted = prediction.settle_s
                # The gate waits at least its own history (half the stop's lowest period and
                # one exposure: app/runs/settle_watch.py), so the console's expected settle
                # is the larger of the plan's prediction and that floor.
                floor = 0.5 / prediction.frequency_hz[:, 0] + robot.camera.exposure_s
                for p, f, s in zip(predicted, floor, gated.settle_s, strict=True):
                    expected = max(p, f)
                    group = floor_error if p <= f else worst_error
                    group.append((abs(expected - s) / s, name, shaping, p, expected, s))
                last_pred = prediction.time_to_last_sharp_s or math.nan
                rows.append(
                    f"| {name} | {shaping or '-'} | {plan.duration_s:.2f} | "
                    + " ".join(f"{v:.2f}" for v in predicted)
                    + " | "
                    + " ".join(f"{v:.2f}" for v in gated.settle_s)
                    + f" | {blurred} of 5 ({max(ungated.blur_at_arrival_px):.2f}) | "
                    f"{blurred_gated} of 5, {gated.unsettled} not settled | "
                    f"{last_pred:.2f} / {gated.last_sharp_s:.2f} |"
                )
        modes_hz = " ".join(f"{f:.1f}" for f in freqs) if freqs is not None else "?"
        print(f"max_blur_px {limit:g}; lowest mode at the five stops {modes_hz} Hz\n")
        print(header)
        print("|" + "---|" * 8)
        for row in rows:
            print(row)
        worker.close()
    print("\nPredicted vs simulated settle, stops where the plan predicts a wait beyond the")
    print("gate's own history:")
    for error, name, shaping, p, _, s in sorted(worst_error, key=lambda e: -e[0]):
        print(f"  {name} {shaping or '-'}: predicted {p:.2f} s, simulated {s:.2f} s, {error:.0%}")
    within = sum(e[0] <= 0.2 for e in worst_error)
    print(f"  within 20 %: {within} of {len(worst_error)}")
    worst = max(floor_error, default=None, key=lambda e: e[0])
    within = sum(e[0] <= 0.2 for e in floor_error)
    print(f"The other {len(floor_error)} stops (prediction under the gate's history): the gate's")
    print(f"history as the expected settle, within 20 % at {within} of {len(floor_error)}", end="")
    if worst is not None:
        _, name, shaping, _, f, s = worst
        print(f"; worst {name} {shaping or '-'}: {f:.3f} s expected, {s:.3f} s simulated")
    else:
        print()
    median_ms, worst_ms = watch_cost_ms()
    print(
        f"\nSettle watch, one verdict per 200-cycle sync over a 30 s unsettled dwell: "
        f"median {median_ms:.2f} ms, worst {worst_ms:.2f} ms"
    )
    print(f"\n({time.perf_counter() - started:.0f} s)")


if __name__ == "__main__":
    main()
