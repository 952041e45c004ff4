"""The fault matrix: every injectable fault at the start, middle and end of a long segment.

Run: ``.venv/bin/python bench/fault_matrix.py`` (the drive's cycle in the link process, as
in the console; ``--link thread``: in this thread). Prints docs/fault_matrix.md's tables in
Markdown: per case the speed when the cause struck, the detection time and distance, the
stopping distance measured against the allowed one, the end states, the recorded reason
and whether the next run completed after the recovery; then the full recorded messages.

The cases and the measurements are ``tests/reliability/faultcases.py`` (the same code the
test ``tests/reliability/test_fault_matrix.py`` asserts on). Simulated clock: deterministic,
the same figures on every machine; only the wall time varies.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # the cases live in the test tree, shared with the test

from tests.reliability.faultcases import (  # noqa: E402
    TOLERANCE_MM,
    WHEN,
    FaultOutcome,
    all_cases,
    paper_setup,
    run_case,
)

MESSAGE_CHARS = 90


def _short(text: str) -> str:
    text = text.replace("|", "/")
    return text if len(text) <= MESSAGE_CHARS else text[: MESSAGE_CHARS - 1] + "…"


def row(out: FaultOutcome) -> str:
    ok = "yes" if out.recovery.ok and out.within_bound else "NO"
    steps = " + ".join(out.recovery.steps)
    return (
        f"| `{out.kind}` | {out.when} | {out.speed_at_fault_mm_s:.1f} "
        f"| {out.detection_s * 1000:.0f} ms, {out.detection_mm:.2f} mm "
        f"| {out.stopping_mm:.2f} | {out.allowed_mm:.2f} "
        f"| {out.drive_state} / {out.run_state} | {_short(out.run_reason)} "
        f"| {ok} ({steps}) |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--link",
        choices=("thread", "process"),
        default="process",
        help="where the drive's cycle runs: the drive link process, as in the console "
        "(default), or this thread",
    )
    link = parser.parse_args().link
    setup = paper_setup()
    started = time.perf_counter()
    outcomes = [run_case(kind, when, setup, link) for kind, when in all_cases()]
    wall = time.perf_counter() - started
    _, plan, _ = setup
    segment = plan.segments[0]
    print(
        f"Segment 1 of {plan.mission.name}: {segment.length_mm:.1f} mm in "
        f"{segment.duration_s:.3f} s, peak {segment.peak_speed_mm_s:.1f} mm/s; quick-stop "
        f"deceleration {outcomes[0].decel_mm_s2:g} mm/s^2; strikes at "
        + ", ".join(f"{w} {f:.0%}" for w, f in WHEN.items())
        + f"; tolerance {TOLERANCE_MM} mm.\n"
    )
    print(
        "| fault | when | speed at fault, mm/s | detection | stopping distance, mm "
        "| allowed, mm | end state (drive / run) | recorded message (run reason) "
        "| recovery OK |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for out in outcomes:
        print(row(out))
    print("\nFull messages (middle of the segment):\n")
    for out in outcomes:
        if out.when != "middle":
            continue
        extra = [
            e["message"] for e in out.events if e["message"].startswith("fault reaction:")
        ]  # an overload's brake instead of a ramp
        print(f"- `{out.kind}`: {out.run_reason}")
        for line in extra:
            print(f"  - then: {line}")
        for refusal in out.recovery.refusals:
            print(f"  - refused: {refusal}")
    print("\nBreakdown (speed at the reaction, braking after it, its own bound):\n")
    print("| fault | when | speed at reaction, mm/s | peak during detection, mm/s "
          "| braking, mm | v_r^2/(2a) + lag + tol, mm |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for out in outcomes:
        print(
            f"| `{out.kind}` | {out.when} | {out.speed_at_reaction_mm_s:.1f} "
            f"| {out.peak_detection_speed_mm_s:.1f} | {out.braking_mm:.2f} "
            f"| {out.braking_allowed_mm:.2f} |"
        )
    failed = [o for o in outcomes if not (o.recovery.ok and o.within_bound)]
    print(
        f"\n{len(outcomes)} cases in {wall:.1f} s of wall time "
        f"(median {sorted(o.wall_s for o in outcomes)[len(outcomes) // 2]:.2f} s a case, "
        "each with its recovery run); "
        + ("all within bound and recovered." if not failed else f"{len(failed)} FAILED.")
    )


if __name__ == "__main__":
    main()
