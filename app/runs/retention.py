"""Telemetry retention: full rate for a set time, a decimated copy after that.

At 50 Hz a run records about 0.8 MB of telemetry a minute (docs/storage.md): 390 MB an
8-hour day, unbounded. A pruning pass at start and then every ``every_s`` replaces the
telemetry of runs that ended more than ``full_rate_s`` ago by a decimated copy
(RunStore.decimate_telemetry). Runs, events and captures are never pruned.
"""

from __future__ import annotations

import logging
import threading
from datetime import UTC, datetime, timedelta

from app.runs.store import Decimation, Retention, RunStore

log = logging.getLogger("cdpr.runs")


def prune_once(
    store: RunStore, full_rate_s: float, rate_hz: float, now: datetime | None = None
) -> list[Decimation]:
    """Decimate every run that ended more than ``full_rate_s`` before ``now``."""
    cutoff = (now or datetime.now(UTC)) - timedelta(seconds=full_rate_s)
    done = store.decimate_telemetry(cutoff.isoformat(timespec="milliseconds"), rate_hz)
    for d in done:
        log.info(
            "run %s: telemetry decimated to %g Hz, %d of %d rows kept",
            d.run_id, d.rate_hz, d.rows_after, d.rows_before,
        )  # fmt: skip
    return done


class TelemetryPruner:
    """A daemon thread that runs ``prune_once`` at start and then every ``every_s``."""

    def __init__(self, store: RunStore, retention: Retention) -> None:
        self.store = store
        self.retention = retention
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="telemetry-pruner", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=10)

    def _run(self) -> None:
        every_s = self.retention.every_s
        while not self._stop.is_set():
            try:
                prune_once(self.store, self.retention.full_rate_s, self.retention.decimated_hz)
            except Exception:  # a failed pass is retried at the next one, and said
                if self._stop.is_set():  # the store closed under us: shutting down
                    return
                log.exception("telemetry pruning failed; it is tried again in %g s", every_s)
            # A pass skips everything while a run is active: try again soon after it ends.
            self._stop.wait(min(every_s, 60.0) if self.store.has_active_run() else every_s)
