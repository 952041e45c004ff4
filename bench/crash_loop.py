"""Crash and restart figures: SIGKILL the real console mid-run and mid-save, many times, and
the emergency stop while the API is under load.

Run: ``.venv/bin/python bench/crash_loop.py`` (30 kills, seed 1; the estop with 0, 8, 16
and 32 loading clients, 3 trials each: about 5 minutes). ``--iterations``, ``--seed``,
``--clients`` and ``--trials`` change that. Prints docs/crash_restart.md's tables in
Markdown.

The kill loop and the estop measurement are ``tests/reliability/crashes.py``, the code the
test ``tests/reliability/test_crash_restart.py`` asserts on with 8 kills and one estop.
Everything listens on loopback; every console is killed when its block ends.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # the harness lives in the test tree, shared with the test

from tests.reliability.console import Workdir, running_console  # noqa: E402
from tests.reliability.crashes import (  # noqa: E402
    KILL_DELAY_S,
    LOAD_MIX,
    EstopRecord,
    KillRecord,
    crash_loop,
    estop_under_load,
)

MIXES = {
    "all": LOAD_MIX,
    "plans": ("plan",),
    "reads": ("drive", "runs", "run", "events", "telemetry", "missions"),
}


def kill_row(r: KillRecord) -> str:
    m = r.missions
    landed = "-" if m.in_flight_landed is None else ("new" if m.in_flight_landed else "old")
    return (
        f"| {r.iteration + 1} | {r.delay_s:.2f} | {r.state_before} "
        f"| {len(r.events_before)} / {r.raw_events} / {r.events_after} "
        f"| {len(r.telemetry_before)} / {r.telemetry_after} "
        f"| {'yes' if r.save_in_flight else 'no'} ({landed}) | {m.files} | {m.temp_files} "
        f"| {r.integrity} / {r.integrity_after} | {r.state_after} | {r.restart_s:.2f} "
        f"| {'yes' if r.ok else 'NO'} |"
    )


def print_kills(records: list[KillRecord], seed: int, wall_s: float) -> None:
    lo, hi = KILL_DELAY_S
    print(
        f"{len(records)} kills (seed {seed}, each {lo:g}-{hi:g} s into a run, uniform), "
        f"{wall_s:.0f} s of wall time.\n"
    )
    print(
        "| kill | after, s | run at kill | events: REST before / DB at kill / REST after "
        "| telemetry rows: REST before / after | save in flight (file holds) | mission files "
        "| temp files left | integrity_check: dead / restarted | run after restart "
        "| restart, s | all checks |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for record in records:
        print(kill_row(record))
    restarts = [r.restart_s for r in records]
    mid_save = sum(r.save_in_flight for r in records)
    landed = sum(bool(r.missions.in_flight_landed) for r in records)
    failed = [r.iteration + 1 for r in records if not r.ok]
    print(
        f"\nAll checks passed on {len(records) - len(failed)} of {len(records)} kills"
        + (f" (failed: {failed})" if failed else "")
        + f". Restart to a healthy /health: median {statistics.median(restarts):.2f} s, "
        f"max {max(restarts):.2f} s. A save was in flight at {mid_save} kills; at {landed} "
        f"of them the file already held the new save; {records[-1].missions.temp_files} "
        "temporary files were left in the missions folder by kills mid-write (never "
        "listed as missions)."
    )


def estop_row(r: EstopRecord, trial: int) -> str:
    lat = sorted(r.load.latencies_s)
    n = sum(r.load.requests.values())
    latency = f"{statistics.median(lat) * 1000:.0f} / {lat[-1] * 1000:.0f}" if lat else "-"
    return (
        f"| {r.clients} | {trial} | {n} ({n / r.load_s:.0f}/s), {r.load.requests['plan']} plans "
        f"| {latency} | {r.response_s * 1000:.0f} "
        f"| {r.aborted_s * 1000:.0f} | {r.speed_mm_s:.0f} mm/s, {r.ramp_s:.2f} s "
        f"| {r.rest_s:.2f} | {r.overhead_s * 1000:+.0f} | {r.max_tick_lag_s * 1000:.0f} "
        f"| {r.drive_lag_s * 1000:.0f} | {r.underrun_cycles} | {r.observed_s:.2f} "
        f"| {r.load.server_errors + r.load.transport_errors} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=30)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--clients", default="0,8,16,32")
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument(
        "--mix",
        choices=sorted(MIXES),
        default="all",
        help="what the loading clients ask for: every kind (reads and plans), plans only, "
        "or reads only",
    )
    args = parser.parse_args()
    mix = MIXES[args.mix]
    levels = [int(c) for c in args.clients.split(",") if c.strip()]
    with tempfile.TemporaryDirectory(prefix="cdpr-crash-") as folder:
        started = time.monotonic()
        if args.iterations > 0:
            kills = Workdir.create(Path(folder) / "kills")
            records = crash_loop(kills, args.iterations, args.seed)
            print_kills(records, args.seed, time.monotonic() - started)
        print(f"\nEmergency stop under load: the loading clients ask for {', '.join(mix)}.")
        print(
            "\n| loading clients | trial | requests during the load | load latency median / "
            "max, ms | estop response, ms | run aborted (drive commanded), ms "
            "| speed, ramp v/a | at rest and disabled, s | beyond the ramp, ms "
            "| worst dispatcher tick lag, ms | drive clock behind wall, ms "
            "| dry-buffer cycles | seen by a polling client, s | load errors |"
        )
        print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
        for clients in levels:
            for trial in range(1, args.trials + 1):  # a fresh console: cadence per trial
                work = Workdir.create(Path(folder) / f"estop-{clients}-{trial}")
                with running_console(work) as console:
                    seed = args.seed * 100 + trial
                    record = estop_under_load(console, clients, seed=seed, mix=mix)
                print(estop_row(record, trial), flush=True)


if __name__ == "__main__":
    main()
