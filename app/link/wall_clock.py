"""What a drive that runs its cycles on wall time would have lived through.

The simulated drive runs exactly the cycles the dispatcher asks for in ``sync``, so it waits
for a late loop and its setpoint buffer never runs dry (``buffer_underrun_cycles`` stays 0).
A real drive runs on its own clock: between two feeds it consumes the wall time that passed.
At each feed this compares the wall time since the previous feed with the setpoint time that
feed left in the buffer; whatever the gap exceeds it by, a real drive would have spent
extrapolating or stopping.
"""

from __future__ import annotations


class WallClockStarvation:
    """Counts the feeds a wall-clock drive would have waited for (see the module docstring)."""

    def __init__(self) -> None:
        self.underrun_ticks = 0  # feeds that came after the buffered setpoints ran out
        self.starved_s = 0.0  # the time the buffer would have been dry, summed
        self._fed_at_s: float | None = None  # wall time of the last feed of an open stream
        self._buffered_s = 0.0  # setpoint time left in the buffer by that feed

    def fed(self, now_s: float, buffered_s: float | None) -> None:
        """A feed at wall time ``now_s`` left ``buffered_s`` of setpoints in the buffer;
        None when no stream is open (paused, ended, not started): nothing can starve."""
        if self._fed_at_s is not None:
            gap_s = now_s - self._fed_at_s - self._buffered_s
            if gap_s > 0:
                self.underrun_ticks += 1
                self.starved_s += gap_s
        self._fed_at_s = None if buffered_s is None else now_s
        self._buffered_s = 0.0 if buffered_s is None else buffered_s

    def forget(self) -> None:
        """The run ended: the next run's first feed starts afresh."""
        self._fed_at_s = None
        self._buffered_s = 0.0
