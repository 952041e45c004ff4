"""A simulated two-winch drive that behaves like a real one (see docs/drive.md).

Cycles run in chunks (up to ``SimulatorConfig.chunk_cycles``, 200 by default): the winch
response of a chunk is one matrix product while no limit binds, sensors, positions and
tensions are vectorized over the chunk, and a chunk stops early at the cycle where a fault
is detected.
Time only passes in ``sync``: the caller paces it (real time for the console, as fast as the
CPU allows for tests).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from app.drive.backend import SIMULATED, DriveBackend
from app.drive.errors import DriveStateError
from app.drive.faults import (
    REACTIONS,
    Disturbance,
    Fault,
    FaultCode,
    FaultKind,
    disturbance_for,
    parse_kind,
)
from app.drive.motion import Motion
from app.drive.protocol import DriveEvent, DriveTelemetry, DriveTrace, FaultInjector
from app.drive.reference import UNBOUNDED, ReferenceGenerator
from app.drive.state_machine import ENABLE_PATH, POWERED, Command, DriveState, next_state
from app.drive.sway import PlatformSway, SwayChunk
from app.drive.winch import ChunkResponse, ServoTuning, WinchPair
from cdpr_core import (
    CdprError,
    KinematicsError,
    RobotConfig,
    cable_lengths_mm,
    driven_tensions_n,
    forward_kinematics,
)

Array = NDArray[np.float64]
S = DriveState
_AT_REST_MM_S = 0.5


@dataclass(frozen=True)
class SimulatorConfig:
    """Sensor quality, monitoring windows and the simulator's own settings.

    ``faults`` injects causes at start: (kind, after_s) pairs, as ``inject_fault`` would.
    """

    sensor_noise_mm: float = 0.0
    sensor_resolution_mm: float = 0.0
    following_error_window_mm: float = 5.0
    following_error_timeout_s: float = 0.05
    tension_timeout_s: float = 0.01
    sensor_tolerance_mm: float = 5.0
    sensor_timeout_s: float = 0.01
    stream_timeout_s: float = 0.1
    chunk_cycles: int = 200
    tuning: ServoTuning = field(default_factory=ServoTuning)
    seed: int | None = 0
    start_position_mm: tuple[float, float] | None = None
    faults: tuple[tuple[str, float], ...] = ()
    # The platform sways on elastic cables (app/drive/sway.py): the honest simulation, so
    # on by default. False keeps the rigid platform, where the true pose is where L2, L3
    # put it (tests that need a rigid reference, benches comparing the two).
    sway: bool = True


# A winch lagging its setpoint by more than this when a tension trips is the likelier
# cause: the servo lags under 0.4 mm on a 200 mm/s plan, a jammed drum 2.5 mm 13 ms in.
BLOCKED_DRUM_LAG_MM = 1.0


def _blocked_drum(
    name: str, cable: str, value: float, j: int, m: _Measured, cfg: SimulatorConfig, t: float
) -> Fault | None:
    """A tension trip while a winch stands behind its setpoint is that drum's fault: on
    elastic cables a blocked drum slackens or overstretches its cable within the tension
    monitor's 10 ms, long before the following error's window would trip. It is reported
    as the following error it is (and braked: a blocked drum cannot ramp), with the
    tension as the evidence (docs/settle.md)."""
    lag = np.abs(m.following_error[j])
    axis = int(np.argmax(lag))
    if lag[axis] <= BLOCKED_DRUM_LAG_MM:
        return None
    drum = ("L2", "L3")[axis]
    how = "fell to" if name == "low" else "rose to"
    return Fault(
        FaultCode.FOLLOWING_ERROR,
        f"{drum} following error {lag[axis]:.1f} mm (setpoint {m.setpoint[j, axis]:.1f} mm, "
        f"actual {m.length23[j, axis]:.1f} mm) while {cable} {how} {value:.1f} N for "
        f"{cfg.tension_timeout_s * 1000:g} ms: the drum is blocked (on the elastic cable the "
        f"tension trips before the {cfg.following_error_window_mm:g} mm window's "
        f"{cfg.following_error_timeout_s * 1000:g} ms)",
        t,
        drum,
        float(lag[axis]),
        BLOCKED_DRUM_LAG_MM,
    )


def _run_lengths(flags: NDArray[np.bool_], carried: int) -> NDArray[np.int64]:
    """Length of the run of True ending at each index; ``carried`` continues a run from before."""
    idx = np.arange(flags.shape[0])
    last_false = np.maximum.accumulate(np.where(flags, -1, idx))
    runs = np.where(last_false < 0, idx + 1 + carried, idx - last_false)
    return np.where(flags, runs, 0)


def _filled(n: int, member: object) -> NDArray[np.object_]:
    """(n,) object array of ``member`` itself: ``np.full`` would store a StrEnum member as a
    plain str, and the trace promises DriveState and Motion members."""
    out = np.empty(n, dtype=object)
    out[:] = member
    return out


@dataclass
class _Measured:
    """One chunk's measurements before deciding how many of its cycles stand."""

    setpoint: Array
    sequence: NDArray[np.int64]
    response: ChunkResponse | None
    length23: Array
    drive_pos: Array
    reference_pos: Array
    sensors: Array
    sensor_true: Array
    position: Array
    tension: Array
    following_error: Array
    true_pos: Array
    sway: SwayChunk
    geometry_ok: bool = True


class SimulatedDrive:
    """The Drive protocol on simulated physics, plus fault injection.

    Thread-safe: every call takes the drive's lock.
    """

    def __init__(
        self,
        robot: RobotConfig,
        config: SimulatorConfig | None = None,
        control_rate_hz: float = 1000.0,
    ) -> None:
        self.robot = robot
        self.config = config or SimulatorConfig()
        self._lock = threading.RLock()
        self._rng = np.random.default_rng(self.config.seed)
        self._state = S.SWITCH_ON_DISABLED
        self._homed = False
        self._rate_hz = float(control_rate_hz)
        self._qs_decel = robot.cable_accel_max_mm_s2
        self._cycle = 0
        self._epoch = (0, 0.0)  # (cycle, t_s) where the current rate took over
        start = self.config.start_position_mm or (robot.home_x_mm, robot.home_y_mm)
        lengths = cable_lengths_mm(robot, [start])[0]
        self._winch = WinchPair(
            robot, self._rate_hz, lengths[1:3], self.config.tuning, self.config.chunk_cycles
        )
        self._ref = ReferenceGenerator(robot, 1 / self._rate_hz, lengths[1:3], 1)
        self._set_timeouts()
        self._fault: Fault | None = None
        self._reaction: str | None = None
        self._stop_reason: str | None = None
        self._schedule: dict[FaultKind, int] = {}
        self._active: set[FaultKind] = set()
        self._disturbance = Disturbance()
        self._events: list[DriveEvent] = []
        self._runs = {"fe": np.zeros(2, np.int64), "low": np.zeros(2, np.int64)}
        self._runs["high"] = np.zeros(2, np.int64)
        self._runs["sensor"] = np.zeros(2, np.int64)
        self._pos_hist: Array = np.zeros((2, 2))  # the last two platform positions
        self._tension: Array = np.zeros(2)
        self._ref_stale = True
        self._sway = PlatformSway(robot, self._rate_hz, np.asarray(start, dtype=np.float64))
        self._place_at(np.asarray(start, dtype=np.float64), lengths)
        self._telemetry: DriveTelemetry | None = None
        for kind, after_s in self.config.faults:
            self.inject_fault(kind, after_s)

    # --- protocol: state -----------------------------------------------------------------

    @property
    def state(self) -> DriveState:
        return self._state

    @property
    def _t_s(self) -> float:
        """Drive time: cycles counted from where the current rate took over."""
        return self._epoch[1] + (self._cycle - self._epoch[0]) / self._rate_hz

    @property
    def homed(self) -> bool:
        return self._homed

    @property
    def control_rate_hz(self) -> float:
        return self._rate_hz

    def telemetry(self) -> DriveTelemetry:
        with self._lock:
            if self._telemetry is None:
                self._telemetry = self._build_telemetry()
            return self._telemetry

    def backend(self) -> DriveBackend:
        return SIMULATED

    @property
    def fault_injector(self) -> FaultInjector:
        return self  # the simulator injects into itself

    def close(self) -> None:
        """Nothing to leave: the simulator holds no bus and no thread."""

    # --- protocol: commands --------------------------------------------------------------

    def command(self, command: Command | str) -> DriveState:
        """One CiA 402 controlword command; returns the new state."""
        with self._lock:
            cmd = Command(command)
            if cmd is Command.QUICK_STOP and self._state is S.OPERATION_ENABLED:
                self._quick_stop("quick stop commanded")
                return self._state
            target, number = next_state(self._state, cmd)
            self._enter(target, f"{cmd} (transition {number})")
            return self._state

    def enable(self) -> None:
        with self._lock:
            if self._state in (S.FAULT, S.FAULT_REACTION_ACTIVE):
                raise DriveStateError(self._fault_words("enable it"), drive_state=str(self._state))
            for cmd in ENABLE_PATH[self._state]:
                self.command(cmd)

    def disable(self) -> None:
        with self._lock:
            if self._state in (S.SWITCH_ON_DISABLED, S.FAULT, S.FAULT_REACTION_ACTIVE):
                return  # nothing is powered (or the fault reaction owns the drive)
            self.command(Command.DISABLE_VOLTAGE)

    def home(self) -> None:
        with self._lock:
            if self._state is not S.OPERATION_ENABLED:
                raise DriveStateError(
                    f"the drive is {self._state}: enable it before homing",
                    drive_state=str(self._state),
                )
            if self._ref.mode is not Motion.HOLD or self._ref.buffered or not self._is_still():
                raise DriveStateError("the platform is moving: home it when it is at rest")
            home = self.robot.home_mm
            self._place_at(home, cable_lengths_mm(self.robot, home)[0])
            self._homed = True
            self._emit(
                "homed",
                f"homed: cable lengths set to those of the home pose ({home[0]:g}, {home[1]:g}) mm",
            )

    def fault_reset(self) -> None:
        with self._lock:
            if self._state is not S.FAULT:
                raise DriveStateError(
                    f"the drive is {self._state}, not in fault: there is nothing to reset",
                    drive_state=str(self._state),
                )
            # In the simulator the injected causes go with the reset, as a technician would
            # remove the cause before resetting.
            self._schedule.clear()
            self._active.clear()
            self._disturbance = Disturbance()
            self._fault = None
            self._reaction = None
            target, number = next_state(self._state, Command.FAULT_RESET)
            self._enter(target, f"fault reset (transition {number})")

    def quick_stop(self, reason: str = "") -> None:
        with self._lock:
            if self._state is S.OPERATION_ENABLED:
                self._quick_stop(reason or "quick stop commanded")
            elif self._state in (S.READY_TO_SWITCH_ON, S.SWITCHED_ON):
                self.command(Command.QUICK_STOP)
            # switch_on_disabled, quick_stop_active, fault states: already stopped or stopping

    def halt(self) -> None:
        with self._lock:
            if self._state is not S.OPERATION_ENABLED:
                raise DriveStateError(
                    f"the drive is {self._state}: only a drive in operation_enabled can halt",
                    drive_state=str(self._state),
                )
            distance = self._ref.ramp_to_rest(self._qs_decel)
            self._invalidate()
            self._emit(
                "stop",
                f"halt: decelerating along the path at {self._qs_decel:g} mm/s^2 "
                f"over {distance:.1f} mm, then holding",
                action="halt",
                stopping_distance_mm=distance,
            )

    def configure(self, control_rate_hz: float, quick_stop_decel_mm_s2: float) -> None:
        with self._lock:
            for name, value in (
                ("control_rate_hz", control_rate_hz),
                ("quick_stop_decel_mm_s2", quick_stop_decel_mm_s2),
            ):
                if not (math.isfinite(value) and value > 0):
                    raise ValueError(f"{name} must be a positive finite number, got {value}")
            if self._ref.mode is not Motion.HOLD or self._ref.buffered:
                raise DriveStateError("the drive is moving: configure it when it is at rest")
            self._qs_decel = float(quick_stop_decel_mm_s2)
            if control_rate_hz != self._rate_hz:
                self._epoch = (self._cycle, self._t_s)
                self._rate_hz = float(control_rate_hz)
                self._winch.set_rate(self._rate_hz)
                self._sway.rate_hz = self._rate_hz
                self._ref.ts_s = 1.0 / self._rate_hz
                self._set_timeouts()
            self._invalidate()

    def stream_setpoints(self, setpoints_mm: Array) -> None:
        with self._lock:
            rows = np.asarray(setpoints_mm, dtype=np.float64)
            if rows.ndim != 2 or rows.shape[1] != 2:
                raise ValueError(f"setpoints_mm must have shape (k, 2), got {rows.shape}")
            if not np.isfinite(rows).all() or (rows <= 0).any():
                raise ValueError("setpoints_mm must be positive finite cable lengths")
            if self._state is not S.OPERATION_ENABLED:
                raise DriveStateError(
                    f"the drive is {self._state}: setpoints are accepted only in operation_enabled",
                    drive_state=str(self._state),
                )
            if not self._homed:
                raise DriveStateError("the drive is not homed: home it before moving")
            if self._ref.mode is Motion.RAMP:
                raise DriveStateError("the drive is stopping: send setpoints once it is at rest")
            if self._disturbance.feeder_stalled:
                return  # the frames are lost on the way; the feeder cannot tell
            self._ref.stream(rows)
            self._invalidate()

    def end_stream(self) -> None:
        with self._lock:
            self._ref.end_stream()

    # --- fault injection (the FaultInjector protocol) -----------------------------------

    def inject_fault(self, kind: FaultKind | str, after_s: float = 0.0) -> None:
        """Make a cause strike ``after_s`` seconds of drive time from now (0: the next cycle).

        The drive then has to detect its consequence; it lasts until ``clear_fault`` or
        ``fault_reset``.
        """
        with self._lock:
            fault_kind = parse_kind(str(kind))
            if not (math.isfinite(after_s) and after_s >= 0):
                raise ValueError(f"after_s must be a finite number >= 0, got {after_s}")
            if self._state in (S.FAULT, S.FAULT_REACTION_ACTIVE):
                raise DriveStateError(self._fault_words("inject another"))
            self._schedule[fault_kind] = self._cycle + round(after_s * self._rate_hz)
            self._emit(
                "injection",
                f"fault injection: {fault_kind} in {after_s:g} s",
                fault_kind=str(fault_kind),
                after_s=after_s,
            )

    def clear_fault(self, kind: FaultKind | str | None = None) -> None:
        """Remove an injected cause (all of them when ``kind`` is None)."""
        with self._lock:
            kinds = list(FaultKind) if kind is None else [parse_kind(str(kind))]
            for k in kinds:
                self._schedule.pop(k, None)
                self._active.discard(k)
            self._disturbance = disturbance_for(self._active, self.robot)
            self._invalidate()

    def nudge_platform(
        self, offset_mm: tuple[float, float], speed_mm_s: tuple[float, float] = (0.0, 0.0)
    ) -> None:
        """Push the platform off where the cables hold it (a hand, a gust): it sways back.

        Simulator only, like fault injection; the winches do not move.
        """
        with self._lock:
            if not self.config.sway:
                raise ValueError("the platform is rigid (SimulatorConfig.sway is False)")
            values = np.array([*offset_mm, *speed_mm_s], dtype=np.float64)
            if values.shape != (4,) or not np.isfinite(values).all():
                raise ValueError("offset_mm and speed_mm_s must be two finite numbers each")
            self._sway.nudge(values[:2], values[2:])
            self._invalidate()

    @property
    def injected_faults(self) -> tuple[str, ...]:
        return tuple(sorted(str(k) for k in self._active | set(self._schedule)))

    def take_events(self) -> list[DriveEvent]:
        with self._lock:
            events, self._events = self._events, []
            return events

    # --- time --------------------------------------------------------------------------

    def sync(self, cycles: int) -> DriveTrace:
        if cycles < 1:
            raise ValueError(f"cycles must be at least 1, got {cycles}")
        with self._lock:
            parts: list[dict[str, NDArray[np.generic]]] = []
            left = cycles
            while left > 0:
                self._strike_due_faults()
                self._advance_modes()
                k = min(left, self.config.chunk_cycles, self._cycles_to_next_change())
                part = self._run_chunk(k)
                parts.append(part)
                left -= int(part["t_s"].shape[0])
            self._telemetry = None
            events, self._events = self._events, []
            joined = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
            return DriveTrace(
                cycle=joined["cycle"].astype(np.int64),
                t_s=joined["t_s"],
                state=joined["state"],
                motion=joined["motion"],
                sequence=joined["sequence"].astype(np.int64),
                setpoint_mm=joined["setpoint_mm"],
                cable_length_mm=joined["cable_length_mm"],
                position_mm=joined["position_mm"],
                drive_position_mm=joined["drive_position_mm"],
                reference_position_mm=joined["reference_position_mm"],
                tension_n=joined["tension_n"],
                following_error_mm=joined["following_error_mm"],
                true_mm=joined["true_mm"],
                telemetry=self.telemetry(),
                events=events,
            )

    # --- the cycle engine ----------------------------------------------------------------

    def _powered(self) -> bool:
        return self._state in POWERED and self._reaction != "brake"

    def _strike_due_faults(self) -> None:
        due = [k for k, at in self._schedule.items() if at <= self._cycle]
        if not due:
            return
        for k in due:
            del self._schedule[k]
            self._active.add(k)
        self._disturbance = disturbance_for(self._active, self.robot)
        if self._disturbance.power_lost and self._state not in (S.FAULT, S.FAULT_REACTION_ACTIVE):
            self._homed = False  # the incremental encoders lose their count with the power
            self._raise_fault(
                Fault(
                    FaultCode.POWER_LOSS,
                    "the DC link voltage collapsed (power loss): the brakes hold the drums; "
                    "the cable lengths are lost, so home again after the fault reset",
                    self._t_s,
                )
            )

    def _advance_modes(self) -> None:
        if self._state is S.FAULT_REACTION_ACTIVE and self._reaction == "brake":
            self._finish_reaction()
            return
        if not self._powered():
            return
        signal = self._ref.update_mode()
        if signal == "stream_lost":
            timeout_ms = self.config.stream_timeout_s * 1000
            self._quick_stop(
                f"setpoint stream lost: no setpoint for {timeout_ms:g} ms; stopping along the path",
                code=FaultCode.SETPOINT_STREAM_LOST,
            )
        elif signal == "underrun":
            self._emit(
                "stream",
                "setpoint buffer ran dry: continuing along the path while waiting "
                f"{self.config.stream_timeout_s * 1000:g} ms for the stream",
            )
        elif signal == "ramp_done":
            if self._state is S.FAULT_REACTION_ACTIVE:
                self._finish_reaction()
            else:
                where = "quick_stop_active" if self._state is S.QUICK_STOP_ACTIVE else "halted"
                self._emit("stop", f"at rest after the stop ({where}), holding", action="rest")

    def _cycles_to_next_change(self) -> int:
        left = self._ref.cycles_left() if self._powered() else UNBOUNDED
        if self._schedule:
            left = min(left, max(1, min(self._schedule.values()) - self._cycle))
        return left

    def _run_chunk(self, k: int) -> dict[str, NDArray[np.generic]]:
        self._ref_stale = False
        m = self._measure(k)
        n, fault = self._detect(m)
        state = self._state
        motion = self._ref.mode if self._powered() else Motion.BRAKE
        if m.response is not None:
            self._winch.commit(m.response, m.setpoint, n)
            self._ref.commit(m.setpoint[:n])
        self._sway.commit(m.sway, n)
        ts = 1.0 / self._rate_hz
        cycles = self._cycle + np.arange(1, n + 1)
        t = self._epoch[1] + (cycles - self._epoch[0]) * ts  # no drift from summing steps
        self._cycle = int(cycles[-1])
        self._pos_hist = np.vstack([self._pos_hist, m.true_pos[:n]])[-2:]
        self._last = {
            "sensors": m.sensors[n - 1],
            "position": m.position[n - 1],
            "drive_pos": m.drive_pos[n - 1],
            "reference_pos": m.reference_pos[n - 1],
            "tension": m.tension[n - 1],
            "fe": m.following_error[n - 1],
        }
        self._tension = m.tension[n - 1]
        if fault is not None:
            self._raise_fault(fault)
        lengths = np.column_stack([m.sensors[:n, 0], m.length23[:n], m.sensors[:n, 1]])
        return {
            "cycle": cycles,
            "t_s": t,
            "state": _filled(n, state),
            "motion": _filled(n, motion),
            "sequence": m.sequence[:n],
            "setpoint_mm": m.setpoint[:n],
            "cable_length_mm": lengths,
            "position_mm": m.position[:n],
            "drive_position_mm": m.drive_pos[:n],
            "reference_position_mm": m.reference_pos[:n],
            "tension_n": m.tension[:n],
            "following_error_mm": m.following_error[:n],
            "true_mm": m.true_pos[:n],
        }

    def _measure(self, k: int) -> _Measured:
        robot, dist = self.robot, self._disturbance
        if self._powered():
            setpoint, sequence = self._ref.peek(k)
            speed_limit = np.where(dist.jammed, 0.0, robot.cable_speed_max_mm_s)
            response: ChunkResponse | None = self._winch.respond(
                setpoint, self._winch.accel_limits_mm_s2(self._tension), speed_limit
            )
            assert response is not None
            length23 = response.length_mm
        else:  # braked: the drums stand still and the setpoint follows the actual length
            response = None
            length23 = np.repeat(self._winch.length_mm[None, :], k, axis=0)
            setpoint, sequence = length23, np.full(k, -1, dtype=np.int64)
        geometry_ok = True
        try:  # one call for where the cables put the platform and where it should be
            both = forward_kinematics(robot, np.vstack([length23, setpoint]), cables=(2, 3))
            drive_pos, reference_pos = both[:k], both[k:]
        except CdprError:
            reference_pos = self._solve(setpoint, (2, 3))
            drive_pos = self._solve(length23, (2, 3))
            geometry_ok = not np.isnan(drive_pos).any()
            drive_pos = np.where(np.isnan(drive_pos), self._pos_hist[-1], drive_pos)
        # The platform sways on the elastic cables behind the winches (app/drive/sway.py);
        # the string pots, and the tensions, see where it truly is.
        sway = self._sway.respond(drive_pos, rigid=not self.config.sway)
        true_pos = drive_pos + sway.offset_mm
        anchors = robot.anchors_mm
        sensor_true = np.column_stack(
            [
                np.hypot(*(true_pos - anchors[0]).T),
                np.hypot(*(true_pos - anchors[3]).T),
            ]
        )
        sensors = sensor_true + np.asarray(dist.sensor_offset_mm)
        if self.config.sensor_noise_mm > 0:
            sensors = sensors + self._rng.normal(0.0, self.config.sensor_noise_mm, sensors.shape)
        if self.config.sensor_resolution_mm > 0:
            res = self.config.sensor_resolution_mm
            sensors = np.round(sensors / res) * res
        sensors = np.where(np.asarray(dist.sensor_lost)[None, :], 0.0, sensors)
        hist = np.vstack([self._pos_hist, true_pos])
        accel = (hist[2:] - 2 * hist[1:-1] + hist[:-2]) * self._rate_hz**2
        accel = accel + np.asarray(dist.external_accel_mm_s2(robot))
        with np.errstate(all="ignore"):
            tension = driven_tensions_n(robot, true_pos, accel)
        return _Measured(
            setpoint=setpoint,
            sequence=sequence,
            response=response,
            length23=length23,
            drive_pos=drive_pos,
            reference_pos=reference_pos,
            sensors=sensors,
            sensor_true=sensor_true,
            position=self._estimate(sensors),
            tension=tension,
            following_error=setpoint - length23,
            true_pos=true_pos,
            sway=sway,
            geometry_ok=geometry_ok,
        )

    def _estimate(self, sensors: Array) -> Array:
        """Platform position from the string pots L1, L4 (NaN where they meet no pose)."""
        return self._solve(sensors, (1, 4))

    def _solve(self, lengths: Array, cables: tuple[int, int]) -> Array:
        """Forward kinematics of a cable pair, NaN on the rows whose lengths meet no pose."""
        out = np.full(lengths.shape, np.nan)
        valid = np.flatnonzero((lengths > 0).all(axis=1))
        for _ in range(2):  # a second try without the rows the first one refused
            if valid.size == 0:
                break
            try:
                out[valid] = forward_kinematics(self.robot, lengths[valid], cables=cables)
                break
            except KinematicsError as exc:
                valid = np.delete(valid, exc.samples)
        return out

    def _detect(self, m: _Measured) -> tuple[int, Fault | None]:
        """How many cycles of the chunk stand, and the fault detected at the last of them."""
        k = m.setpoint.shape[0]
        if self._state not in (S.OPERATION_ENABLED, S.QUICK_STOP_ACTIVE) or not self._powered():
            for runs in self._runs.values():
                runs[:] = 0
            return k, None
        if not m.geometry_ok:
            return 1, Fault(
                FaultCode.CABLE_GEOMETRY,
                f"the winch cable lengths L2 {m.length23[0, 0]:.1f} mm, L3 "
                f"{m.length23[0, 1]:.1f} mm meet no pose: a cable has slipped on its drum",
                self._t_s + 1 / self._rate_hz,
            )
        cfg, robot, rate = self.config, self.robot, self._rate_hz
        mismatch = np.abs(m.sensors - m.sensor_true)
        checks = [
            (
                "fe",
                np.abs(m.following_error) > cfg.following_error_window_mm,
                cfg.following_error_timeout_s,
            ),
            ("low", m.tension < robot.tension_min_n, cfg.tension_timeout_s),
            ("high", m.tension > robot.tension_max_n, cfg.tension_timeout_s),
            ("sensor", mismatch > cfg.sensor_tolerance_mm, cfg.sensor_timeout_s),
        ]
        first: tuple[int, str, int] | None = None
        runs_by_name: dict[str, NDArray[np.int64]] = {}
        for name, flags, timeout_s in checks:
            if not flags.any():  # the usual case: nothing out of bounds in this chunk
                runs_by_name[name] = np.zeros((k, 2), np.int64)
                continue
            limit = max(1, round(timeout_s * rate))
            runs = np.column_stack(
                [_run_lengths(flags[:, a], int(self._runs[name][a])) for a in (0, 1)]
            )
            runs_by_name[name] = runs
            hits = np.argwhere(runs >= limit)
            if hits.size:
                j, axis = int(hits[0, 0]), int(hits[0, 1])
                if first is None or j < first[0]:
                    first = (j, name, axis)
        n = k if first is None else first[0] + 1
        for name, runs in runs_by_name.items():
            self._runs[name] = runs[n - 1].copy()
        if first is None:
            return k, None
        j, name, axis = first
        return n, self._fault_for(name, axis, j, m)

    def _fault_for(self, name: str, axis: int, j: int, m: _Measured) -> Fault:
        cfg, robot = self.config, self.robot
        t = self._t_s + (j + 1) / self._rate_hz
        if name == "fe":
            cable = ("L2", "L3")[axis]
            value = float(m.following_error[j, axis])
            return Fault(
                FaultCode.FOLLOWING_ERROR,
                f"{cable} following error {abs(value):.1f} mm stayed beyond the "
                f"{cfg.following_error_window_mm:g} mm window for "
                f"{cfg.following_error_timeout_s * 1000:g} ms (setpoint "
                f"{m.setpoint[j, axis]:.1f} mm, actual {m.length23[j, axis]:.1f} mm): "
                "the drum is blocked or cannot keep up",
                t,
                cable,
                abs(value),
                cfg.following_error_window_mm,
            )
        if name in ("low", "high"):
            cable = ("T2", "T3")[axis]
            value = float(m.tension[j, axis])
            ms = cfg.tension_timeout_s * 1000
            blocked = _blocked_drum(name, cable, value, j, m, cfg, t)
            if blocked is not None:
                return blocked
            if name == "low":
                return Fault(
                    FaultCode.SLACK_CABLE,
                    f"{cable} fell to {value:.1f} N, below the {robot.tension_min_n:g} N "
                    f"minimum, for {ms:g} ms: the cable is going slack (is the platform "
                    "resting on the wall?)",
                    t,
                    cable,
                    value,
                    robot.tension_min_n,
                )
            return Fault(
                FaultCode.OVERLOAD,
                f"{cable} rose to {value:.1f} N, above the {robot.tension_max_n:g} N "
                f"maximum, for {ms:g} ms: the platform is snagged or overloaded",
                t,
                cable,
                value,
                robot.tension_max_n,
            )
        cable = ("L1", "L4")[axis]
        reading, expected = float(m.sensors[j, axis]), float(m.sensor_true[j, axis])
        return Fault(
            FaultCode.SENSOR_MISMATCH,
            f"string pot {cable} reads {reading:.1f} mm where the winch cables put it at "
            f"{expected:.1f} mm ({abs(reading - expected):.1f} mm apart, tolerance "
            f"{cfg.sensor_tolerance_mm:g} mm): a sensor signal is lost or its cable is caught",
            t,
            cable,
            abs(reading - expected),
            cfg.sensor_tolerance_mm,
        )

    # --- transitions and their effects -------------------------------------------------

    def _enter(self, target: DriveState, why: str) -> None:
        before = self._state
        was_powered = self._powered()
        self._state = target
        if target in (S.OPERATION_ENABLED, S.QUICK_STOP_ACTIVE) and not was_powered:
            self._winch.hold_brake()  # the position demand starts where the drum is
            self._ref.hold(self._winch.length_mm)
        if target not in POWERED:
            self._winch.hold_brake()
            self._ref.hold(self._winch.length_mm)
        if target is S.OPERATION_ENABLED:
            self._stop_reason = None
        self._invalidate()
        if before is not target:
            self._emit(
                "state", f"{before} -> {target}: {why}", previous=str(before), state=str(target)
            )
        if (
            before is S.QUICK_STOP_ACTIVE
            and target is S.OPERATION_ENABLED
            and FaultKind.STALLED_FEEDER in self._active
        ):
            # A stream loss ends in quick_stop_active, where no fault reset can remove the
            # cause: re-enabling restarts the setpoint link, as the reset does for the others.
            self.clear_fault(FaultKind.STALLED_FEEDER)
            self._emit("injection", "setpoint link restarted: stalled_feeder cleared")

    def _quick_stop(self, reason: str, code: FaultCode | None = None) -> None:
        distance = self._ref.ramp_to_rest(self._qs_decel)
        self._stop_reason = reason
        self._enter(S.QUICK_STOP_ACTIVE, reason)
        data: dict[str, object] = {"action": "quick_stop", "stopping_distance_mm": distance}
        if code is not None:  # reported like a fault (an EMCY message), though not one
            data["fault"] = Fault(code, reason, self._t_s).to_dict()
        self._emit(
            "stop",
            f"quick stop: {reason}; decelerating at {self._qs_decel:g} mm/s^2 "
            f"over {distance:.1f} mm",
            **data,
        )

    def _raise_fault(self, fault: Fault) -> None:
        self._fault = fault
        self._reaction = REACTIONS[fault.code]
        self._emit("fault", fault.message, fault=fault.to_dict())
        short = self._torque_short_for_ramp() if self._reaction == "ramp" else None
        if self._reaction == "ramp" and self._powered() and short is None:
            self._ref.ramp_to_rest(self._qs_decel)
            if self._ref.mode is not Motion.RAMP:  # already at rest: no ramp to end the reaction
                self._reaction = "brake"
        else:
            self._reaction = "brake"
        self._enter(S.FAULT_REACTION_ACTIVE, f"fault {fault.code}")
        if short is not None:
            self._emit("stop", f"fault reaction: {short}: the brakes hold the drums at once")
        if self._reaction == "brake":
            self._winch.hold_brake()
            self._ref.hold(self._winch.length_mm)

    def _torque_short_for_ramp(self) -> str | None:
        """Why the winches cannot follow a stop ramp, or None when they can.

        A ramp needs the quick-stop deceleration from both motors on top of holding the
        tension; a tension that takes (nearly) all the torque (an overload) leaves a drum that
        cannot slow down, and ramping on it would carry the platform about twice the stopping
        distance, off the path. The brakes stop it at once instead.
        """
        spare = self._winch.accel_limits_mm_s2(self._tension)
        if (spare >= self._qs_decel).all():
            return None
        axis = int(np.argmin(spare))
        return (
            f"T{axis + 2} {self._tension[axis]:.1f} N leaves the L{axis + 2} winch "
            f"{spare[axis]:.0f} mm/s^2 of the {self._qs_decel:g} mm/s^2 a ramp needs"
        )

    def _finish_reaction(self) -> None:
        self._reaction = None
        self._enter(S.FAULT, "fault reaction done, power off, brakes on")

    def _place_at(self, position_mm: Array, lengths_mm: Array) -> None:
        self._winch.place(lengths_mm[1:3])
        self._sway.place(position_mm)
        self._ref.hold(lengths_mm[1:3])
        self._pos_hist = np.repeat(np.asarray(position_mm, dtype=np.float64)[None, :], 2, axis=0)
        self._tension = driven_tensions_n(self.robot, position_mm, [0.0, 0.0])[0]
        self._last = {
            "sensors": lengths_mm[[0, 3]],
            "position": np.asarray(position_mm, dtype=np.float64),
            "drive_pos": np.asarray(position_mm, dtype=np.float64),
            "reference_pos": np.asarray(position_mm, dtype=np.float64),
            "tension": self._tension,
            "fe": np.zeros(2),
        }
        for runs in self._runs.values():
            runs[:] = 0
        self._invalidate()

    def _set_timeouts(self) -> None:
        self._ref.timeout_cycles = max(1, round(self.config.stream_timeout_s * self._rate_hz))

    def _is_still(self) -> bool:
        return bool(np.abs(self._winch.speed_mm_s).max() < _AT_REST_MM_S)

    def _emit(self, kind: str, message: str, **data: object) -> None:
        self._events.append(DriveEvent(self._t_s, kind, message, dict(data)))

    def _invalidate(self) -> None:
        self._telemetry = None
        self._ref_stale = True

    def _fault_words(self, action: str) -> str:
        if self._fault is None:
            return f"the drive is {self._state}: wait for it to settle, then {action}"
        return (
            f"the drive is in {self._state} ({self._fault.code}: {self._fault.message}): "
            f"reset the fault first, then {action}"
        )

    def _build_telemetry(self) -> DriveTelemetry:
        last = self._last
        setpoint = self._winch.last_setpoint_mm if not self._powered() else self._ref.history[-1]
        ref_pos = last["reference_pos"]
        if self._ref_stale:  # a command moved the reference since the last chunk
            try:
                ref_pos = forward_kinematics(self.robot, setpoint[None, :], cables=(2, 3))[0]
            except CdprError:
                ref_pos = np.full(2, np.nan)
        reference = None if np.isnan(ref_pos).any() else (float(ref_pos[0]), float(ref_pos[1]))
        pos = last["position"]
        position = None if np.isnan(pos).any() else (float(pos[0]), float(pos[1]))
        moving = self._powered() and self._ref.mode is not Motion.HOLD
        s, length = last["sensors"], self._winch.length_mm
        return DriveTelemetry(
            t_s=self._t_s,
            state=self._state,
            homed=self._homed,
            at_rest=not moving and self._is_still(),
            motion=self._ref.mode if self._powered() else Motion.BRAKE,
            control_rate_hz=self._rate_hz,
            quick_stop_decel_mm_s2=self._qs_decel,
            setpoint_mm=(float(setpoint[0]), float(setpoint[1])),
            cable_length_mm=(float(s[0]), float(length[0]), float(length[1]), float(s[1])),
            cable_speed_mm_s=(float(self._winch.speed_mm_s[0]), float(self._winch.speed_mm_s[1])),
            following_error_mm=(float(last["fe"][0]), float(last["fe"][1])),
            tension_n=(float(last["tension"][0]), float(last["tension"][1])),
            position_mm=position,
            drive_position_mm=(float(last["drive_pos"][0]), float(last["drive_pos"][1])),
            reference_position_mm=reference,
            buffered_setpoints=self._ref.buffered,
            setpoints_received=self._ref.received,
            fault=self._fault,
            stop_reason=self._stop_reason,
            injected_faults=self.injected_faults,
        )
