"""CiA 402 over CANopen on the virtual bus: bus load and setpoint timing over the paper's mission.

Run: ``.venv/bin/python bench/bench_canopen.py [--period-ms 4] [--lockstep] [--link thread]``.

The master runs on wall time (its SYNC producer at the cycle period, the link's realtime
ticks), the drive twin and a bus listener on the same virtual bus, all three in the drive
link process as in the console (``--link thread``: in this process, beside the dispatcher,
as before the link process). Prints

- bus load at 1 Mbit/s: computed from the PDO layout (worst-case bit stuffing) and measured
  from every frame a listener on the bus saw (the same frame-size formula, over wall time);
- SYNC jitter: the period between SYNC arrivals at the twin against the set period;
- setpoint margin: how far ahead of their use the interpolation points were in the drive's
  buffer (the fewest buffered setpoints seen at a SYNC while streaming), so how late a
  setpoint frame could have been without starving the drive;
- the dispatcher's cadence (tick lag, wall-clock underruns) and the run's end.

``--lockstep`` instead runs the simulated clock (the master sends each SYNC and waits for the
answers): the time a mission takes when the bus only waits for the twin.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import sys
import tempfile
import time
import uuid
from functools import partial
from pathlib import Path

import can
import numpy as np

from app.drive import Drive, SimulatedDrive
from app.drive.canopen.bus_load import bus_load, frame_bits
from app.drive.canopen.master import CanopenDrive, Pacing
from app.drive.canopen.twin import DriveTwin
from app.link.process_link import ProcessLink
from app.runs import Dispatcher, RunStore
from app.runs.dispatcher import Clock, default_tick_s
from cdpr_core import Mission, RobotConfig, plan_mission

ROOT = Path(__file__).resolve().parent.parent


def kind_of(cob: int) -> str:
    base, node = cob & 0x780, cob & 0x7F
    names = {
        0x080: "SYNC" if node == 0 else "EMCY",
        0x180: "TPDO1",
        0x200: "RPDO1",
        0x280: "TPDO2",
        0x300: "RPDO2",
        0x380: "TPDO3",
        0x480: "TPDO4",
        0x580: "SDO",
        0x600: "SDO",
        0x700: "heartbeat",
    }
    return names.get(base, "NMT" if cob == 0 else "other")


class Counter(can.Listener):
    def __init__(self) -> None:
        self.bits = 0
        self.frames: collections.Counter[str] = collections.Counter()

    def on_message_received(self, msg: can.Message) -> None:
        self.bits += frame_bits(len(msg.data))
        self.frames[kind_of(msg.arbitration_id)] += 1


class MeasuredCanopen(CanopenDrive):
    """The master with its twin and a bus listener on one virtual bus (python-can's virtual
    channels live in one process): in the drive link process too. ``close`` writes what
    the twin and the listener saw to ``stats_path`` as JSON, then leaves the bus."""

    def __init__(self, robot: RobotConfig, period_ms: float, pacing: Pacing, stats: Path) -> None:
        channel = f"bench-{uuid.uuid4().hex[:8]}"
        twin = DriveTwin(SimulatedDrive(robot), (2, 3), "virtual", channel)
        twin.start()
        super().__init__(robot, (2, 3), "virtual", channel, period_ms, pacing=pacing, twin=twin)
        self.owns_twin = True
        self.stats_path = stats
        self.listener_bus = can.Bus(interface="virtual", channel=channel)
        self.counter = Counter()
        self.notifier = can.Notifier(self.listener_bus, [self.counter])
        self.started_at_s = time.monotonic()
        self.start()
        twin.record_sync_times = True

    def close(self) -> None:
        twin = self.twin
        if twin is not None and self.stats_path is not None:
            twin.record_sync_times = False
            self.stats_path.write_text(
                json.dumps(
                    {
                        "sync_times_s": twin.sync_times_s,
                        "syncs": twin.syncs,
                        "min_buffered": twin.min_buffered,
                        "bits": self.counter.bits,
                        "frames": dict(self.counter.frames),
                        "wall_s": time.monotonic() - self.started_at_s,
                        "cpu_s": time.process_time(),
                        "rate_hz": self.control_rate_hz,
                    }
                )
            )
            self.notifier.stop()
            self.listener_bus.shutdown()
        super().close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--period-ms", type=float, default=4.0)
    parser.add_argument("--lockstep", action="store_true")
    parser.add_argument("--lookahead-s", type=float, default=0.1, help="the dispatcher's")
    parser.add_argument("--switch-interval-ms", type=float, default=None)
    parser.add_argument(
        "--link",
        choices=("process", "thread"),
        default="process",
        help="where the master, the twin and the cycle run: the drive link process, as in "
        "the console (default), or this process's dispatcher thread",
    )
    args = parser.parse_args()
    if args.switch_interval_ms is not None:
        sys.setswitchinterval(args.switch_interval_ms / 1000)
    robot = RobotConfig.load(ROOT / "missions" / "robot.json")
    plan = plan_mission(Mission.load(ROOT / "missions" / "paper_example.json"), robot)
    pacing: Pacing = "lockstep" if args.lockstep else "realtime"
    clock: Clock = "simulated" if args.lockstep else "realtime"
    with tempfile.TemporaryDirectory() as tmp:
        stats_path = Path(tmp) / "bus.json"
        make = partial(MeasuredCanopen, robot, args.period_ms, pacing, stats_path)
        link = None
        if args.link == "process":
            link = ProcessLink(
                make, default_tick_s(clock), args.lookahead_s, paced=clock == "realtime"
            )
            drive: Drive = link.drive
        else:
            drive = make()
        drive.enable()
        drive.home()
        store = RunStore(Path(tmp) / "runs.sqlite3")
        dispatcher = Dispatcher(
            drive, store, robot, clock=clock, lookahead_s=args.lookahead_s, link=link
        )
        dispatcher.start()
        t0, cpu0 = time.monotonic(), time.process_time()
        run = dispatcher.dispatch(plan)
        done = dispatcher.wait(run.run_id, timeout_s=600)
        wall_s = time.monotonic() - t0
        cpu_s = time.process_time() - cpu0
        cadence = dispatcher.cadence().to_dict()
        report = dispatcher.report(run.run_id)
        rows = [r for r in dispatcher.telemetry(run.run_id) if r["phase"] == "mission"]
        path_error = [
            float(np.hypot(r["x_mm"] - r["target_x_mm"], r["y_mm"] - r["target_y_mm"]))
            for r in rows
            if r["x_mm"] is not None
        ]
        dispatcher.stop()
        store.close()
        drive.close()  # the link's too: it writes the bus figures as it leaves the bus
        bus = json.loads(stats_path.read_text())

    period_s = args.period_ms / 1000
    gaps_ms = np.diff(np.asarray(bus["sync_times_s"])) * 1000
    dev = np.abs(gaps_ms - args.period_ms)
    print(
        f"run: {done.state} ({done.reason}); wall {wall_s:.2f} s, mission {plan.duration_s:.3f} s"
    )
    where = "the drive link process" if args.link == "process" else "this process"
    print(
        f"CPU of this process: {cpu_s:.1f} s in {wall_s:.1f} s ({cpu_s / wall_s:.0%} of a "
        f"core); master, twin and cycle in {where}"
        + (f" ({bus['cpu_s']:.1f} s of CPU there)" if args.link == "process" else "")
    )
    print(f"load average at the end: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"pacing {pacing}, cycle period {args.period_ms:g} ms, {bus['syncs']} SYNCs")
    print(
        f"bus load at 1 Mbit/s: computed {bus_load(args.period_ms):.1%} "
        f"(2 axes, worst-case stuffing); measured {bus['bits'] / bus['wall_s'] / 1e6:.1%} "
        f"while the bus was up ({bus['bits']} bits in {bus['wall_s']:.2f} s)"
    )
    print("frames:", dict(sorted(bus["frames"].items())))
    if not args.lockstep and gaps_ms.size:
        print(
            f"SYNC period at the twin: mean {gaps_ms.mean():.3f} ms, std {gaps_ms.std():.3f} ms, "
            f"p99 |dev| {np.percentile(dev, 99):.3f} ms, max |dev| {dev.max():.3f} ms, "
            f"min {gaps_ms.min():.3f} ms, max {gaps_ms.max():.3f} ms"
        )
    margin_ms = bus["min_buffered"] / bus["rate_hz"] * 1000
    print(
        f"setpoint margin: fewest buffered at a SYNC while streaming {bus['min_buffered']} "
        f"cycles ({margin_ms:.1f} ms ahead of use)"
    )
    print(
        f"dispatcher: max tick lag {cadence['max_tick_lag_s'] * 1000:.1f} ms, buffer underrun "
        f"cycles {cadence['buffer_underrun_cycles']}, wall-clock underrun ticks "
        f"{cadence['wall_clock_underrun_ticks']}"
    )
    print(
        f"final: {report['run']['reason']}; path error (string pots vs plan, 50 Hz rows) max "
        f"{max(path_error, default=float('nan')):.3f} mm; period {period_s * 1000:g} ms"
    )


if __name__ == "__main__":
    main()
