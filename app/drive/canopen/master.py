"""The Drive protocol over CANopen: a CiA 402 master for the two winch drives.

Interpolated position mode (7) with the drive's setpoint buffer: the dispatcher's setpoints
(one per control cycle, 1 kHz) are sent as one interpolation point per period (every
``cycles_per_sync``-th setpoint, RPDO2, event driven, up to the dispatcher's lookahead ahead
of time) and the drive interpolates between them. A late Python thread then delays only
frames the drive has buffered, not the drive's own cycle (docs/drive.md, "CANopen").

Per SYNC each drive answers with four TPDOs (statusword, mode, reference source, tension;
position and velocity; following error and setpoint sequence; string pot and buffer fill).
``sync`` turns those into a ``DriveTrace`` at the control rate: measured values are
interpolated linearly between two SYNCs, sequence numbers follow the drive's counter.

Pacing: "lockstep" sends each SYNC itself and waits for the answers (the simulated clock:
as fast as the twin answers); "realtime" runs python-canopen's SYNC producer at the cycle
period and ``sync`` takes whatever periods have passed.
"""

from __future__ import annotations

import logging
import math
import struct
import threading
import time
from collections import deque
from functools import partial
from pathlib import Path
from typing import Any, Literal

import can
import canopen
import numpy as np
from canopen.emcy import EmcyError
from canopen.pdo.base import PdoMap
from canopen.sdo.exceptions import SdoAbortedError, SdoCommunicationError
from numpy.typing import NDArray

from app.drive.backend import CanNode, DriveBackend
from app.drive.canopen import cia402
from app.drive.canopen.bus_load import check_cycle_period
from app.drive.canopen.errors import CanopenConfigError
from app.drive.canopen.object_dictionary import (
    DECI_N_PER_N,
    EDS_PATH,
    MOTIONS,
    RPDO_COB_BASE,
    RPDO_MAP,
    TPDO_COB_BASE,
    TPDO_MAP,
    UM_PER_MM,
    load_dictionary,
)
from app.drive.canopen.sdo_abort_codes import abort_words
from app.drive.canopen.twin import DriveTwin
from app.drive.errors import DriveBusError, DriveStateError
from app.drive.faults import EMCY_CODES, Fault, FaultCode
from app.drive.motion import STILL, Motion
from app.drive.protocol import DriveEvent, DriveTelemetry, DriveTrace, FaultInjector
from app.drive.state_machine import ENABLE_PATH, POWERED, Command, DriveState
from cdpr_core import CdprError, KinematicsError, RobotConfig, forward_kinematics

log = logging.getLogger(__name__)
Array = NDArray[np.float64]
S, C = DriveState, Command
Pacing = Literal["lockstep", "realtime"]
_FAULT_OF_EMCY = {code: fault for fault, code in EMCY_CODES.items()}
_AT_REST_MM_S = 0.5
_CABLE = ("L2", "L3")


def check_node_ids(node_ids: tuple[int, ...]) -> tuple[int, int]:
    if len(node_ids) != 2:
        raise CanopenConfigError(
            f"two node ids are needed, one per winch (L2, L3): got {len(node_ids)}"
        )
    for nid in node_ids:
        if not 1 <= nid <= 127:
            raise CanopenConfigError(f"node id {nid} is outside 1..127 (CiA 301 node ids)")
    if node_ids[0] == node_ids[1]:
        raise CanopenConfigError(f"the two winches cannot share node id {node_ids[0]}")
    return node_ids[0], node_ids[1]


def check_interface(interface: str) -> str:
    if interface not in can.VALID_INTERFACES:
        known = ", ".join(sorted(can.VALID_INTERFACES))
        raise CanopenConfigError(f"unknown CAN interface {interface!r}: python-can knows {known}")
    return interface


def _solve(robot: RobotConfig, lengths: Array, cables: tuple[int, int]) -> Array:
    """Forward kinematics of a cable pair, NaN on the rows whose lengths meet no pose."""
    out = np.full(lengths.shape, np.nan)
    valid = np.flatnonzero((lengths > 0).all(axis=1))
    for _ in range(2):
        if valid.size == 0:
            break
        try:
            out[valid] = forward_kinematics(robot, lengths[valid], cables=cables)
            break
        except KinematicsError as exc:
            valid = np.delete(valid, exc.samples)
        except CdprError:
            break
    return out


class _Set:
    """What both drives reported for one SYNC."""

    __slots__ = ("buffered", "fe", "length", "motion", "sensor", "seq", "speed", "tension", "word")

    def __init__(self, values: dict[tuple[int, int, int], int]) -> None:
        def pair(index: int, sub: int = 0) -> Array:
            return np.array([values[(a, index, sub)] for a in (0, 1)], dtype=np.float64)

        self.word = [int(values[(a, 0x6041, 0)]) for a in (0, 1)]
        self.motion = MOTIONS[min(int(values[(0, 0x2011, 0)]), len(MOTIONS) - 1)]
        self.tension = pair(0x2010) / DECI_N_PER_N
        self.length = pair(0x6064) / UM_PER_MM
        self.speed = pair(0x606C) / UM_PER_MM
        self.fe = pair(0x60F4) / UM_PER_MM
        self.seq = int(values[(0, 0x2012, 0)])
        self.sensor = pair(0x60E4, 1) / UM_PER_MM
        self.buffered = int(values[(0, 0x2013, 0)])


class CanopenDrive:
    """A two-winch CiA 402 drive on a CAN bus (see the module docstring).

    Everything that can be wrong with the settings is refused in the constructor, before
    the bus is touched; ``start`` joins the bus, configures the drives by SDO, maps the
    PDOs and starts them (NMT). ``twin`` is the in-process drive twin, if any: it is what
    fault injection acts on (a real drive has none).
    """

    def __init__(
        self,
        robot: RobotConfig,
        node_ids: tuple[int, ...] = (2, 3),
        interface: str = "virtual",
        channel: str = "cdpr",
        cycle_period_ms: float = 4.0,
        *,
        eds_path: Path | str = EDS_PATH,
        pacing: Pacing = "lockstep",
        heartbeat_ms: int = 100,
        heartbeat_consumer_ms: int = 500,
        control_rate_hz: float = 1000.0,
        twin: DriveTwin | None = None,
    ) -> None:
        self.robot = robot
        self.node_ids = check_node_ids(node_ids)
        self.interface = check_interface(interface)
        self.channel = channel
        self.bus_load = check_cycle_period(cycle_period_ms, 2, heartbeat_ms)
        self.od_path = Path(eds_path)
        self._od = [load_dictionary(eds_path, nid) for nid in self.node_ids]
        if pacing not in ("lockstep", "realtime"):
            raise CanopenConfigError(f"pacing must be lockstep or realtime, got {pacing!r}")
        self.period_s = cycle_period_ms / 1000.0
        self._check_rate(control_rate_hz)
        self.pacing: Pacing = pacing
        self.heartbeat_ms = heartbeat_ms
        # 0x1016. Five producer periods, not the usual three: the twin's heartbeat thread
        # shares one interpreter with the master and the dispatcher, and on a loaded
        # machine it was seen 350 ms late (a false loss). A real drive's producer is steadier.
        if heartbeat_consumer_ms <= heartbeat_ms:
            raise CanopenConfigError(
                f"the heartbeat consumer time ({heartbeat_consumer_ms} ms) must exceed the "
                f"producer time ({heartbeat_ms} ms)"
            )
        self.consumer_s = heartbeat_consumer_ms / 1000.0
        self.twin = twin
        self.owns_twin = False  # close() stops the twin too (build_drive's)
        self._rate_hz = float(control_rate_hz)
        self._qs_decel = robot.cable_accel_max_mm_s2
        self.network = canopen.Network()
        self.nodes: list[canopen.RemoteNode] = []
        self._lock = threading.RLock()
        self._rx = threading.Condition()
        self._rx_current: dict[tuple[int, int], dict[tuple[int, int, int], int]] = {}
        self._rx_sets: deque[_Set] = deque()
        self._emcy: deque[tuple[int, EmcyError]] = deque()
        self._events: list[DriveEvent] = []
        self._backlog: list[_Set] = []
        self._cw_base = 0
        self._streaming = False
        self._pending = np.empty((0, 2))
        self._received = 0
        self._cycle = 0
        self._state = S.SWITCH_ON_DISABLED
        self._homed = False
        self._fault: Fault | None = None
        self._lost: Fault | None = None
        self._stop_reason: str | None = None
        self._last: _Set | None = None
        self._prev_set: _Set | None = None
        self._telemetry: DriveTelemetry | None = None
        self.started = False
        self._closed = False
        self._sync_thread: threading.Thread | None = None
        self._sync_stop = threading.Event()

    # --- lifecycle ---------------------------------------------------------------------

    def start(self) -> None:
        """Join the bus; SDO configuration, PDO mapping, NMT start, the first SYNC."""
        self.network.connect(interface=self.interface, channel=self.channel)
        try:
            for axis, (nid, od) in enumerate(zip(self.node_ids, self._od, strict=True)):
                node = canopen.RemoteNode(nid, od)
                node.sdo.RESPONSE_TIMEOUT = 1.0  # a loaded twin may answer late; not lost
                self.network.add_node(node)
                node.emcy.add_callback(partial(self._on_emcy, axis))
                self.nodes.append(node)
            for axis in range(len(self.nodes)):
                self._wait_heartbeat(axis)
                self._configure_node(axis)
            for node in self.nodes:
                node.nmt.state = "OPERATIONAL"
            self.started = True
            self._start_sync()
            first = self._next_set()
            if first is None:
                raise CanopenConfigError(self._lost.message if self._lost else "no PDO answer")
            self._backlog.append(first)
            self._last = first
            self._state = cia402.state_of(self._last.word[0])
        except Exception:
            self.close()
            raise

    def close(self) -> None:
        """Stop SYNC, leave the bus (and stop the twin this drive owns); a second call does
        nothing."""
        if self._closed:
            return
        self._closed = True
        self._sync_stop.set()
        if self._sync_thread is not None:
            self._sync_thread.join(1.0)
            self._sync_thread = None
        self.network.disconnect()
        self.started = False
        if self.owns_twin and self.twin is not None:
            self.twin.stop()
            self.twin = None

    def _start_sync(self) -> None:
        if self.pacing == "realtime":
            self._sync_stop = threading.Event()
            self._sync_thread = threading.Thread(
                target=self._produce_sync, args=(self._sync_stop,), name="canopen-sync", daemon=True
            )
            self._sync_thread.start()

    def _produce_sync(self, stop: threading.Event) -> None:
        """SYNC at the cycle period. Not python-canopen's producer: python-can's periodic
        task catches up after a stall with a burst of SYNCs, and a drive slaved to SYNC would
        run through its setpoint buffer in that burst. Here a late SYNC is only late."""
        next_at = time.monotonic()
        while not stop.is_set():
            next_at += self.period_s
            delay = next_at - time.monotonic()
            if delay > 0:
                stop.wait(delay)
            else:
                next_at = time.monotonic()  # behind: start the schedule again from now
            if self._lost is None and not stop.is_set():
                self.network.sync.transmit()

    def _wait_heartbeat(self, axis: int) -> None:
        node = self.nodes[axis]
        try:
            if node.nmt.timestamp is None:
                node.nmt.wait_for_heartbeat(max(1.0, 3 * self.heartbeat_ms / 1000.0))
        except canopen.nmt.NmtError:
            raise CanopenConfigError(
                f"node {node.id} ({_CABLE[axis]} winch) sends no heartbeat on "
                f"{self.interface}:{self.channel}: is the drive powered and on the bus?"
            ) from None

    def _configure_node(self, axis: int) -> None:
        """SDO configuration and PDO mapping of one drive (pre-operational)."""
        exponent = -3 if self.period_s * 1000 < 256 else -2
        value = round(self.period_s / 10.0**exponent)
        for index, sub, val, what in (
            (0x1017, 0, self.heartbeat_ms, "producer heartbeat time"),
            (0x1006, 0, round(self.period_s * 1e6), "communication cycle period"),
            (0x60C2, 1, value, "interpolation time period"),
            (0x60C2, 2, exponent, "interpolation time index"),
            (0x2014, 0, round(self._rate_hz), "control rate"),
            (0x6085, 0, round(self._qs_decel * UM_PER_MM), "quick stop deceleration"),
            (0x6098, 0, cia402.HOMING_ON_CURRENT_POSITION, "homing method"),
            (0x6060, 0, cia402.MODE_INTERPOLATED_POSITION, "modes of operation"),
        ):
            self._write(axis, index, sub, val, what)
        node, nid = self.nodes[axis], self.node_ids[axis]
        try:
            node.rpdo.read(from_od=True)  # type: ignore[no-untyped-call]
            node.tpdo.read(from_od=True)  # type: ignore[no-untyped-call]
            for n, layout in RPDO_MAP.items():
                self._map(node.rpdo[n], layout, RPDO_COB_BASE[n] + nid, 255)
            for n, layout in TPDO_MAP.items():
                self._map(node.tpdo[n], layout, TPDO_COB_BASE[n] + nid, 1)
                node.tpdo[n].add_callback(partial(self._on_tpdo, axis, n))
            node.rpdo.save()  # type: ignore[no-untyped-call]
            node.tpdo.save()  # type: ignore[no-untyped-call]
        except SdoAbortedError as exc:
            raise CanopenConfigError(
                f"node {node.id} refused its PDO mapping: {abort_words(exc.code)}"
            ) from None

    @staticmethod
    def _map(pdo: PdoMap, layout: tuple[tuple[int, int, int], ...], cob_id: int, kind: int) -> None:
        pdo.clear()
        for index, sub, _bits in layout:
            pdo.add_variable(index, sub)
        pdo.cob_id = cob_id
        pdo.trans_type = kind
        pdo.enabled = True

    # --- receive (the network's thread) ------------------------------------------------

    def _on_tpdo(self, axis: int, n: int, pdo: PdoMap) -> None:
        values = {(axis, v.index, v.subindex): int(v.raw) for v in pdo}
        with self._rx:
            self._rx_current[(axis, n)] = values
            if len(self._rx_current) == 2 * len(TPDO_MAP):
                merged: dict[tuple[int, int, int], int] = {}
                for part in self._rx_current.values():
                    merged.update(part)
                self._rx_sets.append(_Set(merged))
                self._rx_current = {}
                self._rx.notify_all()

    def _on_emcy(self, axis: int, emcy: EmcyError) -> None:
        with self._rx:
            self._emcy.append((axis, emcy))

    # --- protocol: state ---------------------------------------------------------------

    @property
    def state(self) -> DriveState:
        return self._state

    @property
    def control_rate_hz(self) -> float:
        return self._rate_hz

    @property
    def cycles_per_sync(self) -> int:
        return round(self.period_s * self._rate_hz)

    def nmt_states(self) -> dict[int, str]:
        return {nid: node.nmt.state for nid, node in zip(self.node_ids, self.nodes, strict=True)}

    def telemetry(self) -> DriveTelemetry:
        with self._lock:
            if self._telemetry is None:
                self._telemetry = self._build_telemetry()
            return self._telemetry

    # --- protocol: commands ------------------------------------------------------------

    def enable(self) -> None:
        with self._lock:
            self._refuse_if_lost("enable it")
            if self._state in (S.FAULT, S.FAULT_REACTION_ACTIVE):
                raise DriveStateError(self._fault_words("enable it"), drive_state=str(self._state))
            for command in ENABLE_PATH[self._state]:
                self._command(command)
            self._stop_reason = None

    def disable(self) -> None:
        with self._lock:
            if self._lost is not None or self._state in (
                S.SWITCH_ON_DISABLED,
                S.FAULT,
                S.FAULT_REACTION_ACTIVE,
            ):
                return
            self._command(C.DISABLE_VOLTAGE)

    def home(self) -> None:
        with self._lock:
            self._refuse_if_lost("home it")
            if self._state is not S.OPERATION_ENABLED:
                raise DriveStateError(
                    f"the drive is {self._state}: enable it before homing",
                    drive_state=str(self._state),
                )
            telemetry = self.telemetry()
            if self._streaming or telemetry.motion is not Motion.HOLD or not telemetry.at_rest:
                raise DriveStateError("the platform is moving: home it when it is at rest")
            for axis in (0, 1):
                self._write(axis, 0x6060, 0, cia402.MODE_HOMING, "modes of operation (homing)")
            try:
                for axis in (0, 1):
                    self._write(
                        axis, 0x6040, 0, self._cw_base | cia402.CW_IP_ENABLE, "homing start"
                    )
            finally:
                for axis in (0, 1):
                    self._write(axis, 0x6040, 0, self._cw_base, "controlword")
                    self._write(axis, 0x6060, 0, cia402.MODE_INTERPOLATED_POSITION, "mode")
            self._homed = True
            home = self.robot.home_mm
            self._emit(
                "homed",
                f"homed (CiA 402 homing method {cia402.HOMING_ON_CURRENT_POSITION}): cable "
                f"lengths set to those of the home pose ({home[0]:g}, {home[1]:g}) mm",
            )
            self._refresh()

    def fault_reset(self) -> None:
        with self._lock:
            if self._lost is not None:
                if not self._heartbeats_fresh():
                    raise DriveStateError(
                        f"{self._lost.message}; no fault reset until its heartbeat returns"
                    )
                self._lost = None
                self._fault = None
                self._start_sync()  # the heartbeat is back: SYNC again
            if self._state is not S.FAULT and self._fault is None:
                raise DriveStateError(
                    f"the drive is {self._state}, not in fault: there is nothing to reset",
                    drive_state=str(self._state),
                )
            for word in (cia402.CONTROLWORD[C.FAULT_RESET], 0):
                for axis in (0, 1):
                    self._write(axis, 0x6040, 0, word, "controlword (fault reset)")
            self._cw_base = 0
            self._fault = None
            self._refresh_state("fault reset (transition 15)")
            self._refresh()

    def quick_stop(self, reason: str = "") -> None:
        with self._lock:
            if self._lost is None and self._state not in (
                S.OPERATION_ENABLED,
                S.READY_TO_SWITCH_ON,
                S.SWITCHED_ON,
            ):
                return  # already stopped or stopping
            if self._state is S.OPERATION_ENABLED:
                self._stop_reason = reason or "quick stop commanded"
            self._end_stream_locally()
            self._cw_base = cia402.CONTROLWORD[C.QUICK_STOP]
            self._send_controlword(self._cw_base)
            self._emit(
                "stop",
                f"quick stop: {self._stop_reason or reason}; controlword 0x{self._cw_base:04X} "
                "sent to both drives",
                action="quick_stop",
            )
            self._refresh()

    def halt(self) -> None:
        with self._lock:
            if self._state is not S.OPERATION_ENABLED or self._lost is not None:
                raise DriveStateError(
                    f"the drive is {self._state}: only a drive in operation_enabled can halt",
                    drive_state=str(self._state),
                )
            self._end_stream_locally()
            self._send_controlword(self._cw_base | cia402.CW_HALT)
            self._emit(
                "stop",
                f"halt: controlword bit 8 sent; decelerating along the path at "
                f"{self._qs_decel:g} mm/s^2, then holding",
                action="halt",
            )
            self._refresh()

    def configure(self, control_rate_hz: float, quick_stop_decel_mm_s2: float) -> None:
        with self._lock:
            for name, value in (
                ("control_rate_hz", control_rate_hz),
                ("quick_stop_decel_mm_s2", quick_stop_decel_mm_s2),
            ):
                if not (math.isfinite(value) and value > 0):
                    raise ValueError(f"{name} must be a positive finite number, got {value}")
            self._check_rate(control_rate_hz)
            self._refuse_if_lost("configure it")
            for axis in (0, 1):
                self._write(
                    axis,
                    0x6085,
                    0,
                    round(quick_stop_decel_mm_s2 * UM_PER_MM),
                    "quick stop deceleration",
                )
                self._write(axis, 0x2014, 0, round(control_rate_hz), "control rate")
            self._qs_decel = float(quick_stop_decel_mm_s2)
            self._rate_hz = float(control_rate_hz)
            self._telemetry = None

    def stream_setpoints(self, setpoints_mm: Array) -> None:
        with self._lock:
            rows = np.asarray(setpoints_mm, dtype=np.float64)
            if rows.ndim != 2 or rows.shape[1] != 2:
                raise ValueError(f"setpoints_mm must have shape (k, 2), got {rows.shape}")
            if not np.isfinite(rows).all() or (rows <= 0).any():
                raise ValueError("setpoints_mm must be positive finite cable lengths")
            self._refuse_if_lost("stream to it")
            if self._state is not S.OPERATION_ENABLED:
                raise DriveStateError(
                    f"the drive is {self._state}: setpoints are accepted only in operation_enabled",
                    drive_state=str(self._state),
                )
            if not self._homed:
                raise DriveStateError("the drive is not homed: home it before moving")
            if self._last is not None and self._last.motion is Motion.RAMP:
                raise DriveStateError("the drive is stopping: send setpoints once it is at rest")
            if not self._streaming:
                self._streaming = True
                self._send_controlword(self._cw_base | cia402.CW_IP_ENABLE)
            self._pending = np.vstack([self._pending, rows])
            self._send_points()
            self._telemetry = None

    def end_stream(self) -> None:
        with self._lock:
            if not self._streaming:
                return
            cps = self.cycles_per_sync
            left = self._pending.shape[0] % cps
            if left:  # the drive takes whole periods: hold the last setpoint to the end of one
                pad = np.repeat(self._pending[-1:], cps - left, axis=0)
                self._pending = np.vstack([self._pending, pad])
            self._send_points()
            self._streaming = False
            self._send_controlword(self._cw_base)

    def take_events(self) -> list[DriveEvent]:
        with self._lock:
            events, self._events = self._events, []
            return events

    # --- what it is, and what injects its faults -------------------------------------

    def backend(self) -> DriveBackend:
        nmt = self.nmt_states() if self.nodes else {}
        nodes = tuple(
            CanNode(nid, cable, nmt.get(nid, "unknown"))
            for nid, cable in zip(self.node_ids, _CABLE, strict=True)
        )
        where = f"{self.interface}:{self.channel}"
        twin = ", with the drive twin (the simulator as CiA 402 slaves)" if self.twin else ""
        names = ", ".join(f"node {n.node_id} ({n.axis}) {n.nmt_state}" for n in nodes)
        return DriveBackend(
            kind="canopen",
            description=f"CiA 402 over CANopen on {where}: {names}{twin}",
            fault_injection=self.twin is not None,
            interface=self.interface,
            channel=self.channel,
            cycle_period_ms=self.period_s * 1000.0,
            nodes=nodes,
            twin=self.twin is not None,
        )

    @property
    def fault_injector(self) -> FaultInjector | None:
        """The in-process drive twin (faults strike its simulator), None on a real bus."""
        return self.twin

    # --- time --------------------------------------------------------------------------

    def sync(self, cycles: int) -> DriveTrace:
        if cycles < 1:
            raise ValueError(f"cycles must be at least 1, got {cycles}")
        with self._lock:
            cps = self.cycles_per_sync
            sets, self._backlog = self._backlog, []
            if self.pacing == "lockstep":
                while len(sets) * cps < cycles and self._lost is None:
                    got = self._next_set()
                    if got is None:
                        break
                    sets.append(got)
            elif self._lost is None:
                got = self._next_set()
                if got is not None:
                    sets.append(got)
                with self._rx:
                    while self._rx_sets:
                        sets.append(self._rx_sets.popleft())
            trace = self._trace(sets, max(1, -(-cycles // cps)))
            self._telemetry = None
            events, self._events = self._events, []
            return DriveTrace(**trace, telemetry=self.telemetry(), events=events)

    def _next_set(self) -> _Set | None:
        """The drives' answers to the next SYNC; None (and the link-lost fault) when a
        heartbeat stops first."""
        if self.pacing == "lockstep":
            self.network.sync.transmit()
        while True:
            with self._rx:
                self._rx.wait_for(lambda: bool(self._rx_sets), timeout=0.05)
                got = self._rx_sets.popleft() if self._rx_sets else None
            if not self._heartbeats_fresh():  # PDOs may still come: the heartbeat decides
                self._link_lost()
                return None
            if got is not None:
                self._absorb(got)
                return got

    def _absorb(self, got: _Set) -> None:
        self._cycle += self.cycles_per_sync
        self._take_emcy()
        state = cia402.state_of(got.word[0])
        if S.FAULT in (state, cia402.state_of(got.word[1])):
            state = S.FAULT  # the joint drive: a fault on one node is the drive's
        if state is not self._state:
            before, self._state = self._state, state
            self._emit(
                "state",
                f"{before} -> {state}: statusword 0x{got.word[0]:04X}",
                previous=str(before),
                state=str(state),
            )
            if state is not S.OPERATION_ENABLED:
                self._end_stream_locally()
        self._last = got

    def _take_emcy(self) -> None:
        with self._rx:
            frames = list(self._emcy)
            self._emcy.clear()
        t_s = self._cycle / self._rate_hz
        for axis, emcy in frames:
            if emcy.code & 0xFF00 == 0:
                continue  # error reset
            node = self.nodes[axis]
            code = _FAULT_OF_EMCY.get(emcy.code)
            words = self._read_text(axis, 0x2020) or (
                f"{code or 'fault'}: {emcy.get_desc().lower()} error reported by EMCY "
                f"0x{emcy.code:04X} (its words could not be read from 0x2020 by SDO)"
            )
            value = struct.unpack_from("<f", emcy.data)[0] if len(emcy.data) >= 4 else math.nan
            where = (
                f"EMCY 0x{emcy.code:04X} from node {node.id}, error register 0x{emcy.register:02X}"
            )
            if code is None:
                self._emit("drive", f"{where}: {words}", emcy_code=f"0x{emcy.code:04X}")
                continue
            fault = Fault(code, words, t_s, _CABLE[axis], None if math.isnan(value) else value)
            data = {"fault": fault.to_dict(), "emcy": where}
            if code is FaultCode.SETPOINT_STREAM_LOST:
                self._stop_reason = words  # the drive quick-stops by itself: not a fault state
                self._emit("stop", f"quick stop: {words} ({where})", action="quick_stop", **data)
                continue
            self._fault = fault
            if code is FaultCode.POWER_LOSS:
                self._homed = False  # the drive's incremental encoders lost their count
            self._emit("fault", words, **data)

    def _link_lost(self) -> None:
        ages = self._heartbeat_ages()
        axis = int(np.argmax(ages))
        node = self.nodes[axis]
        message = (
            f"heartbeat of node {node.id} ({_CABLE[axis]} winch) lost: none for "
            f"{ages[axis]:.2f} s against a consumer time of {self.consumer_s:g} s; quick stop "
            "sent, the drive's state is unknown until its heartbeat returns"
        )
        fault = Fault(FaultCode.LINK_LOST, message, self._cycle / self._rate_hz, _CABLE[axis])
        self._lost = self._fault = fault
        self._end_stream_locally()
        self._cw_base = cia402.CONTROLWORD[C.QUICK_STOP]
        self._send_controlword(self._cw_base)  # in case the drive still listens
        before, self._state = self._state, S.FAULT
        self._emit("fault", message, fault=fault.to_dict())
        self._emit("state", f"{before} -> fault: {message}", previous=str(before), state="fault")
        self._sync_stop.set()  # the drives are gone: SYNC would only load the bus

    def _heartbeat_ages(self) -> list[float]:
        now = time.time()
        return [now - (node.nmt.timestamp or 0.0) for node in self.nodes]

    def _heartbeats_fresh(self) -> bool:
        return max(self._heartbeat_ages()) <= self.consumer_s

    # --- the trace ---------------------------------------------------------------------

    def _trace(self, sets: list[_Set], want_periods: int) -> dict[str, Any]:
        """Rows at the control rate from the SYNC answers; the last values are held when no
        answer came (a lost link)."""
        cps = self.cycles_per_sync
        last = self._last
        assert last is not None
        if not sets:
            sets = [last] * want_periods
            self._cycle += cps * want_periods
        k = len(sets) * cps
        prev = self._prev_set or sets[0]
        frac = (np.arange(cps) + 1.0) / cps
        cols: dict[str, list[Array]] = {n: [] for n in ("length", "fe", "tension", "sensor")}
        sequence = np.full(k, -1, dtype=np.int64)
        states, motions = [], []
        for i, cur in enumerate(sets):
            for name in cols:
                a, b = getattr(prev, name), getattr(cur, name)
                cols[name].append(a[None, :] + (b - a)[None, :] * frac[:, None])
            streamed = min(max(cur.seq - max(prev.seq, -1), 0), cps)
            if streamed:
                sequence[i * cps : i * cps + streamed] = np.arange(
                    prev.seq + 1, prev.seq + 1 + streamed
                )
            state = self._state if self._lost is not None else cia402.state_of(cur.word[0])
            states += [state] * cps
            motions += [(Motion.BRAKE if self._lost is not None else cur.motion)] * cps
            prev = cur
        self._prev_set = prev
        length, fe = np.vstack(cols["length"]), np.vstack(cols["fe"])
        sensor, tension = np.vstack(cols["sensor"]), np.vstack(cols["tension"])
        setpoint = length + fe
        cycle = self._cycle - k + np.arange(1, k + 1, dtype=np.int64)
        drive_pos = _solve(self.robot, length, (2, 3))
        return {
            "cycle": cycle,
            "t_s": cycle / self._rate_hz,
            "state": np.array(states, dtype=object),
            "motion": np.array(motions, dtype=object),
            "sequence": sequence,
            "setpoint_mm": setpoint,
            "cable_length_mm": np.column_stack([sensor[:, 0], length, sensor[:, 1]]),
            "position_mm": _solve(self.robot, sensor, (1, 4)),
            "drive_position_mm": drive_pos,
            "reference_position_mm": _solve(self.robot, setpoint, (2, 3)),
            "tension_n": tension,
            "following_error_mm": fe,
        }

    def _build_telemetry(self) -> DriveTelemetry:
        last = self._last
        assert last is not None
        setpoint = last.length + last.fe
        both = _solve(self.robot, np.vstack([last.length, setpoint, last.sensor]), (2, 3))
        pos = _solve(self.robot, last.sensor[None, :], (1, 4))[0]
        motion = (
            Motion.BRAKE if self._lost is not None or self._state not in POWERED else last.motion
        )
        at_rest = motion in STILL and float(np.abs(last.speed).max()) < _AT_REST_MM_S

        def xy(p: Array) -> tuple[float, float] | None:
            return None if np.isnan(p).any() else (float(p[0]), float(p[1]))

        drive_pos = xy(both[0]) or (math.nan, math.nan)
        return DriveTelemetry(
            t_s=self._cycle / self._rate_hz,
            state=self._state,
            homed=self._homed,
            at_rest=at_rest,
            motion=motion,
            control_rate_hz=self._rate_hz,
            quick_stop_decel_mm_s2=self._qs_decel,
            setpoint_mm=(float(setpoint[0]), float(setpoint[1])),
            cable_length_mm=(
                float(last.sensor[0]),
                float(last.length[0]),
                float(last.length[1]),
                float(last.sensor[1]),
            ),
            cable_speed_mm_s=(float(last.speed[0]), float(last.speed[1])),
            following_error_mm=(float(last.fe[0]), float(last.fe[1])),
            tension_n=(float(last.tension[0]), float(last.tension[1])),
            position_mm=xy(pos),
            drive_position_mm=drive_pos,
            reference_position_mm=xy(both[1]),
            buffered_setpoints=(last.buffered if self._streaming else 0) + self._pending.shape[0],
            setpoints_received=self._received,
            fault=self._fault,
            stop_reason=self._stop_reason,
            injected_faults=() if self.twin is None else self.twin.sim.injected_faults,
        )

    # --- helpers -------------------------------------------------------------------------

    def _check_rate(self, control_rate_hz: float) -> None:
        cps = self.period_s * control_rate_hz
        if abs(cps - round(cps)) > 1e-6 or round(cps) < 1:
            raise CanopenConfigError(
                f"a {self.period_s * 1000:g} ms cycle is {cps:g} control cycles at "
                f"{control_rate_hz:g} Hz: the drive interpolates whole cycles per period"
            )

    def _command(self, command: Command) -> None:
        word = cia402.CONTROLWORD[command]
        for axis in (0, 1):
            self._write(axis, 0x6040, 0, word, f"controlword ({command})")
        self._cw_base = word
        self._refresh_state(f"{command}")
        self._refresh()

    def _refresh_state(self, why: str) -> None:
        """Read the statusword by SDO (the command's effect, without waiting for a SYNC)."""
        word = self._read(0, 0x6041)
        state = cia402.state_of(word)
        if state is not self._state:
            before, self._state = self._state, state
            self._emit(
                "state",
                f"{before} -> {state}: {why} (statusword 0x{word:04X})",
                previous=str(before),
                state=str(state),
            )
        self._telemetry = None

    def _refresh(self) -> None:
        """The next SYNC's answers, so telemetry shows a command's effect (kept for the next
        trace)."""
        if self._lost is None:
            if self.pacing == "realtime":  # the answers to SYNCs sent before the command
                with self._rx:
                    queued = list(self._rx_sets)
                    self._rx_sets.clear()
                for old in queued:
                    self._absorb(old)
                    self._backlog.append(old)
            got = self._next_set()
            if got is not None:
                self._backlog.append(got)
        self._telemetry = None

    def _send_points(self) -> None:
        cps = self.cycles_per_sync
        whole = self._pending.shape[0] // cps
        for j in range(whole):
            point = self._pending[(j + 1) * cps - 1]
            for axis, node in enumerate(self.nodes):
                pdo = node.rpdo[2]
                pdo[0].raw = round(float(point[axis]) * UM_PER_MM)
                pdo.transmit()
        self._pending = self._pending[whole * cps :]
        self._received += whole * cps

    def _send_controlword(self, word: int) -> None:
        for node in self.nodes:
            pdo = node.rpdo[1]
            pdo[0].raw = word
            pdo[1].raw = cia402.MODE_INTERPOLATED_POSITION
            pdo.transmit()

    def _end_stream_locally(self) -> None:
        self._streaming = False
        self._pending = np.empty((0, 2))

    def _write(self, axis: int, index: int, sub: int, value: int, what: str) -> None:
        node = self.nodes[axis]
        try:
            entry = node.sdo[index]
            target = entry if sub == 0 and not hasattr(entry, "__getitem__") else entry[sub]
            target.raw = value
        except SdoAbortedError as exc:
            why = self._read_text(axis, 0x2021)
            raise DriveBusError(
                f"node {node.id} ({_CABLE[axis]} winch) refused {what} "
                f"(0x{index:04X}:{sub:02X} = {value}): {abort_words(exc.code)}"
                + (f": {why}" if why else ""),
                abort_code=f"0x{exc.code:08X}",
                node_id=node.id,
            ) from None
        except SdoCommunicationError as exc:
            raise DriveBusError(
                f"node {node.id} ({_CABLE[axis]} winch) does not answer an SDO write of {what}: "
                f"{exc}"
            ) from None

    def _read(self, axis: int, index: int) -> int:
        try:
            return int(self.nodes[axis].sdo[index].raw)
        except (SdoAbortedError, SdoCommunicationError) as exc:
            raise DriveBusError(
                f"node {self.nodes[axis].id} cannot be read at 0x{index:04X}: {exc}"
            ) from None

    def _read_text(self, axis: int, index: int) -> str:
        try:
            return str(self.nodes[axis].sdo[index].raw)
        except (SdoAbortedError, SdoCommunicationError):
            return ""

    def _refuse_if_lost(self, action: str) -> None:
        if self._lost is not None:
            raise DriveStateError(f"{self._lost.message}: reset the fault, then {action}")

    def _fault_words(self, action: str) -> str:
        if self._fault is None:
            return f"the drive is {self._state}: wait for it to settle, then {action}"
        return (
            f"the drive is in {self._state} ({self._fault.code}: {self._fault.message}): "
            f"reset the fault first, then {action}"
        )

    def _emit(self, kind: str, message: str, **data: object) -> None:
        self._events.append(DriveEvent(self._cycle / self._rate_hz, kind, message, dict(data)))
        self._telemetry = None
