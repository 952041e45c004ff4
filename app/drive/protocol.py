"""What the console needs of a drive: the ``Drive`` protocol and the values it returns.

A real drive (CANopen CiA 402, EtherCAT CoE) implements the same calls: the state machine
commands (``enable`` walks shutdown, switch on, enable operation), homing, quick stop,
halt, cyclic synchronous position setpoints for L2 and L3 (``stream_setpoints``) and
``sync``, which lets control cycles pass (a real drive waits for the bus; the simulator
computes them) and returns what the drive measured in them.

Cable quantities are ordered L1..L4 where all four appear, (L2, L3) for the driven pair,
(T2, T3) for tensions; positions are (x, y) mm on the wall.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from app.drive.backend import DriveBackend
from app.drive.faults import Fault, FaultKind
from app.drive.motion import Motion
from app.drive.state_machine import DriveState

Array = NDArray[np.float64]


def _pair(values: Any) -> list[float] | None:
    if values is None:
        return None
    return [float(v) for v in values]


@dataclass(frozen=True)
class DriveTelemetry:
    """The drive's state at the end of the last cycle.

    ``position_mm`` is estimated from the string-pot sensors L1, L4 (None when their
    readings meet no pose); ``drive_position_mm`` from the winch encoders L2, L3.
    ``motion`` is where the reference came from in the last cycle (``Motion``).
    """

    t_s: float
    state: DriveState
    homed: bool
    at_rest: bool
    motion: Motion
    control_rate_hz: float
    quick_stop_decel_mm_s2: float
    setpoint_mm: tuple[float, float]
    cable_length_mm: tuple[float, float, float, float]
    cable_speed_mm_s: tuple[float, float]
    following_error_mm: tuple[float, float]
    tension_n: tuple[float, float]
    position_mm: tuple[float, float] | None
    drive_position_mm: tuple[float, float]
    reference_position_mm: tuple[float, float] | None
    buffered_setpoints: int
    setpoints_received: int
    fault: Fault | None
    stop_reason: str | None
    injected_faults: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        pos = self.position_mm
        return {
            "t_s": self.t_s,
            "state": str(self.state),
            "homed": self.homed,
            "at_rest": self.at_rest,
            "motion": str(self.motion),
            "control_rate_hz": self.control_rate_hz,
            "quick_stop_decel_mm_s2": self.quick_stop_decel_mm_s2,
            "setpoint_mm": {"L2": self.setpoint_mm[0], "L3": self.setpoint_mm[1]},
            "cable_length_mm": dict(
                zip(("L1", "L2", "L3", "L4"), self.cable_length_mm, strict=True)
            ),
            "cable_speed_mm_s": {"L2": self.cable_speed_mm_s[0], "L3": self.cable_speed_mm_s[1]},
            "following_error_mm": {
                "L2": self.following_error_mm[0],
                "L3": self.following_error_mm[1],
            },
            "tension_n": {"T2": self.tension_n[0], "T3": self.tension_n[1]},
            "x_mm": None if pos is None else pos[0],
            "y_mm": None if pos is None else pos[1],
            "drive_position_mm": _pair(self.drive_position_mm),
            "reference_position_mm": _pair(self.reference_position_mm),
            "buffered_setpoints": self.buffered_setpoints,
            "setpoints_received": self.setpoints_received,
            "fault": None if self.fault is None else self.fault.to_dict(),
            "stop_reason": self.stop_reason,
            "injected_faults": list(self.injected_faults),
        }


@dataclass(frozen=True)
class DriveEvent:
    """Something the drive did or noticed: a state change, a fault, homing, a stop."""

    t_s: float
    kind: str  # "state", "fault", "homed", "stop", "injection", "configured"
    message: str
    data: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"t_s": self.t_s, "kind": self.kind, "message": self.message, **self.data}


@dataclass(frozen=True)
class DriveTrace:
    """What the drive measured in each of the k cycles of one ``sync``.

    cycle (k,) int: the drive's cycle counter; t_s (k,); state (k,) object: DriveState;
    motion (k,) object: the ``Motion`` of each cycle (where the reference came from);
    sequence (k,) int: the sequence number of the streamed setpoint executed in that cycle
    (its index in the order received), -1 where the drive made the reference itself
    (hold, ramp, extrapolation); setpoint_mm (k, 2); cable_length_mm (k, 4) (L1, L4 as the
    sensors read them); position_mm (k, 2) from the sensors, NaN where they meet no pose;
    drive_position_mm (k, 2) from L2, L3; reference_position_mm (k, 2) where the setpoints
    put it (NaN where they meet no pose); tension_n (k, 2); following_error_mm (k, 2).
    ``events`` are the drive's events since the previous sync (or ``take_events``), oldest
    first. true_mm (k, 2): the simulator's true platform pose, swaying on the elastic cables
    (drive_position_mm is where L2, L3 would hold it rigidly); None from a real drive.
    """

    cycle: NDArray[np.int64]
    t_s: Array
    state: NDArray[np.object_]
    motion: NDArray[np.object_]
    sequence: NDArray[np.int64]
    setpoint_mm: Array
    cable_length_mm: Array
    position_mm: Array
    drive_position_mm: Array
    reference_position_mm: Array
    tension_n: Array
    following_error_mm: Array
    telemetry: DriveTelemetry
    events: list[DriveEvent]
    true_mm: Array | None = None

    @property
    def cycles(self) -> int:
        return int(self.t_s.shape[0])


@runtime_checkable
class FaultInjector(Protocol):
    """Causes that strike a simulated drive (app/drive/faults.py), kept apart from ``Drive``:
    the simulator implements it, and so does the CANopen drive twin (it injects into the
    simulator behind the bus); a real drive has nothing to inject into, and its
    ``Drive.fault_injector`` is None.

    Injection never sets a fault: the drive has to detect the consequence, as a real one
    would.
    """

    def inject_fault(self, kind: FaultKind, after_s: float = 0.0) -> None:
        """Make ``kind`` strike ``after_s`` seconds of drive time from now (0: next cycle)."""

    def clear_fault(self, kind: FaultKind | None = None) -> None:
        """Remove an injected cause (all of them when ``kind`` is None)."""


@runtime_checkable
class Drive(Protocol):
    """A two-axis winch drive in cyclic synchronous position mode (CiA 402 shaped).

    Commands raise app.drive.errors.DriveStateError, in words, when the state forbids them
    (DriveBusError when a drive on a bus refuses or does not answer).
    """

    @property
    def state(self) -> DriveState: ...

    def telemetry(self) -> DriveTelemetry: ...

    def backend(self) -> DriveBackend:
        """Which drive this is (simulated, or CANopen with its bus and nodes)."""

    @property
    def fault_injector(self) -> FaultInjector | None:
        """What injects faults into this drive, or None when nothing can (a real drive)."""

    def close(self) -> None:
        """Leave the bus and stop the drive's threads (the console is stopping)."""

    def enable(self) -> None:
        """Walk the state machine to operation_enabled (from switch_on_disabled,
        ready_to_switch_on, switched_on or quick_stop_active)."""

    def disable(self) -> None:
        """Disable voltage: switch_on_disabled, the brakes hold the drums."""

    def home(self) -> None:
        """Set the measured cable lengths to those of the home pose (operation_enabled, at rest)."""

    def fault_reset(self) -> None:
        """Leave fault for switch_on_disabled."""

    def quick_stop(self, reason: str = "") -> None:
        """Decelerate to rest along the path at the quick-stop deceleration, then hold in
        quick_stop_active."""

    def halt(self) -> None:
        """Decelerate to rest along the path and hold, staying in operation_enabled."""

    def configure(self, control_rate_hz: float, quick_stop_decel_mm_s2: float) -> None:
        """Set the cycle rate and the quick-stop deceleration (only while at rest)."""

    def stream_setpoints(self, setpoints_mm: Array) -> None:
        """Append (k, 2) length setpoints of L2, L3, one per cycle, to the drive's buffer."""

    def end_stream(self) -> None:
        """The last setpoint has been sent: once the buffer is empty, hold it."""

    def sync(self, cycles: int) -> DriveTrace:
        """Let ``cycles`` control cycles pass; what was measured in them."""

    def take_events(self) -> list[DriveEvent]:
        """The events the next ``sync`` would return, oldest first, handed out now instead
        (so a dispatcher can tell the events before a run from those of the run)."""
