"""SIGKILL of the real console during runs and mission saves, restarts, and the emergency
stop under load. More iterations and the figures: ``bench/crash_loop.py``,
docs/crash_restart.md.
"""

from __future__ import annotations

from pathlib import Path

from .console import Workdir, running_console
from .crashes import KILL_DELAY_S, KillRecord, crash_loop, estop_under_load

ITERATIONS = 8
SEED = 20261214


def test_sigkill_during_runs_and_saves_loses_nothing_that_was_committed(tmp_path: Path) -> None:
    work = Workdir.create(tmp_path)
    records = crash_loop(work, ITERATIONS, SEED)
    assert len(records) == ITERATIONS
    for record in records:
        _assert_kill_was_survived(record)
    # The seeded kill moments spread over the window, and the hammer was mid-save at most
    # of them: the kills did land during mission saves.
    delays = sorted(r.delay_s for r in records)
    assert delays[0] < 1.0 and delays[-1] > 2.0 and delays[-1] <= KILL_DELAY_S[1]
    assert sum(r.save_in_flight for r in records) >= ITERATIONS // 2


def _assert_kill_was_survived(record: KillRecord) -> None:
    where = f"kill {record.iteration} after {record.delay_s:.2f} s"
    assert record.returncode == -9, where
    assert record.state_before == "running", where
    # The database the dead process left opens cleanly, the run still marked active.
    assert record.integrity == "ok", where
    assert record.raw_state == "running", where
    # After the restart: interrupted, in words, with every event and telemetry row that
    # REST returned before the kill, then exactly one more event, the interruption.
    assert record.state_after == "interrupted", where
    assert record.reason_after.startswith("the console stopped while the run was running"), where
    assert "last known position" in record.reason_after or "position is unknown" in (
        record.reason_after
    ), where
    assert record.events_prefix_ok and record.telemetry_prefix_ok, where
    assert len(record.events_before) >= 2, where  # queued, running (and captures)
    assert record.events_after == record.raw_events + 1, where
    assert record.only_interrupted_added, where
    assert record.telemetry_after >= len(record.telemetry_before), where
    assert record.integrity_after == "ok", where
    # No mission file half-written: each parses and holds a whole save.
    assert record.missions.ok, (where, record.missions)
    assert record.missions_listed_ok, where
    assert record.ok, where


def test_the_emergency_stop_stops_a_run_while_the_api_is_under_load(tmp_path: Path) -> None:
    work = Workdir.create(tmp_path)
    with running_console(work) as console:
        record = estop_under_load(console, clients=8, seed=SEED)
    assert record.run_reason == "emergency stop"
    assert record.drive_state == "switch_on_disabled"
    assert record.speed_mm_s > 150.0  # it stopped from the cruise, not from rest
    # The load was real: many requests completed meanwhile, none failed on the server.
    assert sum(record.load.requests.values()) >= 40 and record.load.requests["plan"] >= 5
    assert record.load.server_errors == 0 and record.load.transport_errors == 0
    # Generous bounds on the safety reaction (the figures are in docs/crash_restart.md):
    # accepted and commanded within 3 s, at rest and disabled within the ramp plus 3 s.
    assert record.response_s < 3.0
    assert record.aborted_s < 3.0
    assert record.rest_s < record.ramp_s + 3.0
