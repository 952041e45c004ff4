"""The simulator as CiA 402 slaves on a CAN bus: one ``canopen.LocalNode`` per winch.

Each winch drive is a node of its own (node ids L2, L3), as two servo drives would be on a
real robot, so the master, the settings and the bus load are those of the real thing. The
two nodes share one ``SimulatedDrive`` because the two cables share one platform: the
simulator's physics, its single state machine and its fault detection are joint. Both nodes
report that one state; a controlword the drive is already in (the second node's copy of a
command) changes nothing.

What python-canopen's LocalNode does not do, this code does (see INSPECTION.md):
- on every SYNC it runs one interpolation period of the simulator and sends its TPDOs, packed
  from the mapping in its own object dictionary (so a mapping written by SDO takes effect);
- it decodes its RPDOs by their mapping and acts on controlword, mode and interpolation data;
- it sends an EMCY frame for each fault (and for the setpoint-stream-loss quick stop) the
  simulator detects, after writing the words into 0x2020 for the master to read by SDO.

Interpolated position mode: each RPDO2 point is the target at the end of the next
interpolation period; the twin interpolates linearly between points at the simulator's
control rate, so the 1 kHz loop runs in the drive, never in Python on the bus.
"""

from __future__ import annotations

import logging
import struct
import threading
from collections import deque
from functools import partial
from pathlib import Path
from typing import Any

import canopen
import numpy as np
from canopen.sdo.exceptions import SdoAbortedError

from app.drive.canopen import cia402
from app.drive.canopen.object_dictionary import (
    DECI_N_PER_N,
    EDS_PATH,
    MOTIONS,
    RPDO_COB_BASE,
    UM_PER_MM,
    load_dictionary,
    variable,
)
from app.drive.canopen.sdo_abort_codes import DEVICE_STATE, VALUE_INVALID, VALUE_TOO_LOW
from app.drive.errors import DriveError, DriveStateError
from app.drive.faults import FaultKind
from app.drive.protocol import DriveEvent, DriveTrace
from app.drive.simulator import SimulatedDrive
from app.drive.state_machine import TRANSITIONS, Command, DriveState

log = logging.getLogger(__name__)
S, C = DriveState, Command
SYNC_COB_ID = 0x80
_AXIS_OF = {"L2": 0, "T2": 0, "L1": 0, "L3": 1, "T3": 1, "L4": 1}
# Targets each command leads to: a drive already there ignores the command (the second
# node's copy of it, or a controlword repeated in an RPDO).
_TARGETS: dict[Command, set[DriveState]] = {}
for (_state, _cmd), (_target, _n) in TRANSITIONS.items():
    _TARGETS.setdefault(_cmd, set()).add(_target)


def _error_register(emcy_code: int) -> int:
    """CiA 301 0x1001: bit 0 generic, 2 voltage, 4 communication, 5 profile, 7 manufacturer."""
    if emcy_code >= 0xFF00:
        return 0x81
    if emcy_code & 0xF000 == 0x3000:
        return 0x05
    if emcy_code == 0x8250:
        return 0x11
    return 0x21


class DriveTwin:
    """``SimulatedDrive`` behind two CiA 402 nodes on ``interface``/``channel``."""

    def __init__(
        self,
        sim: SimulatedDrive,
        node_ids: tuple[int, ...] = (2, 3),
        interface: str = "virtual",
        channel: str = "cdpr",
        eds_path: Path | str = EDS_PATH,
    ) -> None:
        if len(node_ids) != 2:
            raise ValueError(f"the twin has one node per winch L2, L3: got {len(node_ids)} ids")
        self.sim = sim
        self.node_ids = tuple(node_ids)
        self.interface, self.channel = interface, channel
        self.nodes = [canopen.LocalNode(nid, load_dictionary(eds_path, nid)) for nid in node_ids]
        self.network = canopen.Network()
        self._lock = threading.RLock()
        self._cw = [0, 0]
        self._mode = [cia402.MODE_INTERPOLATED_POSITION] * 2
        self._points: list[deque[float]] = [deque(), deque()]
        self._prev_mm = np.zeros(2)
        self._ip_active = False
        self._seq = -1  # the last streamed setpoint the simulator ran (monotone)
        self._silent = False
        self._rpdo_subs: dict[tuple[int, int], int] = {}
        # Layouts read from the object dictionary, cached until an SDO write changes them
        # (decoding them at every SYNC cost more than the simulator's own cycles).
        self._layouts: dict[tuple[int, int], list[tuple[int, int, int]]] = {}
        self._tpdos: list[list[tuple[int, list[tuple[int, int]]]]] | None = None
        self._cps: int | None = None
        self._vars: list[dict[tuple[int, int], Any]] = [{}, {}]
        self.syncs = 0
        self.sync_times_s: list[float] = []  # arrival time of each SYNC (for the bench)
        self.record_sync_times = False
        self.min_buffered = 1 << 30  # fewest setpoints buffered at a SYNC while streaming

    # --- lifecycle -----------------------------------------------------------------------

    def start(self) -> None:
        """Join the bus, boot (boot-up frame, heartbeat) and wait in pre-operational."""
        self.network.connect(interface=self.interface, channel=self.channel)
        self.network.subscribe(SYNC_COB_ID, self._on_sync)
        for axis, node in enumerate(self.nodes):
            self.network.add_node(node)
            node.add_write_callback(partial(self._on_write, axis))  # type: ignore[no-untyped-call]
            for n in RPDO_COB_BASE:
                self._subscribe_rpdo(axis, n)
            self._publish_axis(axis, self.sim.telemetry(), None)
            self.network.send_message(0x700 + self.node_ids[axis], bytes([0]))  # boot-up
            node.nmt.state = "PRE-OPERATIONAL"  # starts the heartbeat producer (0x1017)

    def stop(self) -> None:
        for node in self.nodes:
            node.nmt.stop_heartbeat()  # type: ignore[no-untyped-call]
        self.network.disconnect()

    def silence(self) -> None:
        """The twin drops off the bus: no heartbeat, no answer to anything (a cut cable)."""
        with self._lock:
            self._silent = True
            for node in self.nodes:
                node.nmt.stop_heartbeat()  # type: ignore[no-untyped-call]
                self.network.unsubscribe(node.sdo.rx_cobid)

    # --- fault injection (the FaultInjector protocol): into the simulator behind the bus --

    def inject_fault(self, kind: FaultKind | str, after_s: float = 0.0) -> None:
        """The cause strikes the simulator; the master learns of it as it would of a real
        drive's fault, by an EMCY frame."""
        self.sim.inject_fault(kind, after_s)

    def clear_fault(self, kind: FaultKind | str | None = None) -> None:
        self.sim.clear_fault(kind)

    # --- receive ------------------------------------------------------------------------

    def _subscribe_rpdo(self, axis: int, n: int) -> None:
        node = self.nodes[axis]
        old = self._rpdo_subs.pop((axis, n), None)
        if old is not None:
            self.network.unsubscribe(old)
        cob_id = self._raw(axis, 0x1400 + n - 1, 1)
        if not cob_id & 0x80000000:  # bit 31: the PDO is not valid
            cob = cob_id & 0x7FF
            self.network.subscribe(cob, partial(self._on_rpdo, axis, n))
            self._rpdo_subs[(axis, n)] = cob
        del node

    def _on_rpdo(self, axis: int, n: int, can_id: int, data: bytearray, timestamp: float) -> None:
        with self._lock:
            if self._silent or self.nodes[axis].nmt.state != "OPERATIONAL":
                return
            offset = 0
            for index, sub, bits in self._mapping(axis, 0x1600 + n - 1):
                od = variable(self.nodes[axis].object_dictionary, index, sub)
                raw = bytes(data[offset : offset + bits // 8])
                offset += bits // 8
                value = od.decode_raw(raw)
                self.nodes[axis].data_store.setdefault(index, {})[sub] = raw
                try:
                    self._apply(axis, index, int(value))
                except (DriveError, ValueError) as exc:
                    # An RPDO has no answer: the refusal is kept for the master to read.
                    self._set(axis, 0x2021, 0, str(exc))
                    log.info("node %d ignored 0x%04X: %s", self.nodes[axis].id, index, exc)

    def _on_write(
        self, axis: int, *, index: int, subindex: int, od: Any, data: bytes, **_: Any
    ) -> None:
        """An SDO download: refused with an abort code (words in 0x2021) when the drive
        cannot take it."""
        with self._lock:
            value = od.decode_raw(data)
            if 0x1600 <= index <= 0x1BFF or index in (0x60C2, 0x2014):
                # takes effect at the next SYNC (LocalNode stores the value after this call)
                self._layouts.clear()
                self._tpdos = None
                self._cps = None
            try:
                if index in (0x1400, 0x1401) and subindex == 1:
                    self.nodes[axis].data_store.setdefault(index, {})[1] = bytes(data)
                    self._subscribe_rpdo(axis, index - 0x1400 + 1)
                elif index == 0x6085:
                    if value <= 0:
                        raise SdoAbortedError(VALUE_TOO_LOW)
                    self.sim.configure(self.sim.control_rate_hz, value / UM_PER_MM)
                elif index == 0x2014:
                    if value <= 0:
                        raise SdoAbortedError(VALUE_TOO_LOW)
                    self.sim.configure(float(value), self.sim.telemetry().quick_stop_decel_mm_s2)
                elif index == 0x60C2 and self._ip_active:
                    raise DriveStateError("the interpolation period cannot change while streaming")
                elif index == 0x6098 and value != cia402.HOMING_ON_CURRENT_POSITION:
                    raise SdoAbortedError(VALUE_INVALID)
                elif index in (0x6040, 0x6060):
                    self._apply(axis, index, int(value))
            except DriveError as exc:
                self._set(axis, 0x2021, 0, exc.detail)
                raise SdoAbortedError(DEVICE_STATE) from None
            except ValueError as exc:
                self._set(axis, 0x2021, 0, str(exc))
                raise SdoAbortedError(VALUE_INVALID) from None

    def _apply(self, axis: int, index: int, value: int) -> None:
        if index == 0x6040:
            try:
                self._controlword(axis, value)
            finally:  # the statusword answers at once, not only at the next SYNC
                telemetry = self.sim.telemetry()
                for a in (0, 1):
                    self._publish_axis(a, telemetry, None)
        elif index == 0x6060:
            self._mode[axis] = value
            self._set(axis, 0x6061, 0, value)
        elif index == 0x60C1:
            self._point(axis, value / UM_PER_MM)

    def _controlword(self, axis: int, word: int) -> None:
        previous, self._cw[axis] = self._cw[axis], word
        sim = self.sim
        state = sim.state
        if word & cia402.CW_FAULT_RESET:
            if not previous & cia402.CW_FAULT_RESET and state is S.FAULT:
                sim.fault_reset()
                for a, node in enumerate(self.nodes):
                    self._set(a, 0x603F, 0, 0)
                    self._set(a, 0x1001, 0, 0)
                    node.emcy.reset()
            return
        command = cia402.command_of(word, state)
        if command is C.DISABLE_VOLTAGE:
            sim.disable()
        elif command is C.QUICK_STOP:
            sim.quick_stop("quick stop commanded on the bus")
        elif command is not None and state not in _TARGETS[command]:
            sim.command(command)
        if sim.state is not S.OPERATION_ENABLED:
            self._ip_active = False
            return
        rising = word & ~previous
        if self._mode[axis] == cia402.MODE_HOMING:
            if rising & cia402.CW_IP_ENABLE:
                sim.home()
            return
        if rising & cia402.CW_HALT:
            self._ip_active = False
            self._points = [deque(), deque()]
            sim.halt()
        elif rising & cia402.CW_IP_ENABLE:
            self._ip_active = True
            self._points = [deque(), deque()]
            self._prev_mm = np.asarray(sim.telemetry().setpoint_mm, dtype=np.float64)
        elif previous & ~word & cia402.CW_IP_ENABLE and self._ip_active:
            self._ip_active = False
            sim.end_stream()

    def _point(self, axis: int, target_mm: float) -> None:
        if not self._ip_active:
            return
        self._points[axis].append(target_mm)
        while self._points[0] and self._points[1]:
            target = np.array([self._points[0].popleft(), self._points[1].popleft()])
            cps = self._cycles_per_sync()
            steps = np.arange(1, cps + 1)[:, None] / cps
            rows = self._prev_mm + (target - self._prev_mm) * steps
            self._prev_mm = target
            self.sim.stream_setpoints(rows)

    def _on_sync(self, can_id: int, data: bytearray, timestamp: float) -> None:
        with self._lock:
            if self._silent or any(n.nmt.state != "OPERATIONAL" for n in self.nodes):
                return
            if self.record_sync_times:
                self.sync_times_s.append(timestamp)
            trace = self.sim.sync(self._cycles_per_sync())
            self.syncs += 1
            self._emcy(trace.events)
            telemetry = trace.telemetry
            if self._ip_active:
                self.min_buffered = min(self.min_buffered, telemetry.buffered_setpoints)
            for axis in (0, 1):
                self._publish_axis(axis, telemetry, trace)
            for axis in (0, 1):
                self._send_tpdos(axis)

    # --- send ----------------------------------------------------------------------------

    def _emcy(self, events: list[DriveEvent]) -> None:
        for event in events:
            fault = event.data.get("fault")
            if not isinstance(fault, dict):
                continue
            code = int(str(fault["emcy_code"]), 16)
            axis = _AXIS_OF.get(str(fault.get("axis")), 0)
            for a in (0, 1):
                self._set(a, 0x2020, 0, str(fault["message"]))
                self._set(a, 0x603F, 0, code)
                self._set(a, 0x1001, 0, _error_register(code))
            value = fault.get("value")
            extra = struct.pack("<fB", float(value) if value is not None else float("nan"), axis)
            self.nodes[axis].emcy.send(code, _error_register(code), extra)

    def _publish_axis(self, axis: int, telemetry: Any, trace: DriveTrace | None) -> None:
        state = telemetry.state
        word = cia402.statusword(state)
        if telemetry.at_rest:
            word |= cia402.SW_TARGET_REACHED
        if state is S.OPERATION_ENABLED and (
            self._ip_active or (self._mode[axis] == cia402.MODE_HOMING and telemetry.homed)
        ):
            word |= cia402.SW_IP_MODE_ACTIVE
        if trace is not None:
            streamed = trace.sequence[trace.sequence >= 0]
            if streamed.size:
                self._seq = max(self._seq, int(streamed.max()))
        sensor = telemetry.cable_length_mm[0 if axis == 0 else 3]
        values = {
            (0x6041, 0): word,
            (0x2011, 0): MOTIONS.index(telemetry.motion),
            (0x2010, 0): round(
                float(np.clip(telemetry.tension_n[axis], -3276, 3276)) * DECI_N_PER_N
            ),
            (0x6064, 0): round(telemetry.cable_length_mm[axis + 1] * UM_PER_MM),
            (0x606C, 0): round(telemetry.cable_speed_mm_s[axis] * UM_PER_MM),
            (0x60F4, 0): round(telemetry.following_error_mm[axis] * UM_PER_MM),
            (0x2012, 0): self._seq,
            (0x60E4, 1): round(sensor * UM_PER_MM),
            (0x2013, 0): min(telemetry.buffered_setpoints, 0xFFFF),
        }
        for (index, sub), value in values.items():
            self._set(axis, index, sub, value)

    def _send_tpdos(self, axis: int) -> None:
        if self._tpdos is None:
            self._tpdos = [self._tpdo_layout(a) for a in (0, 1)]
        store = self.nodes[axis].data_store
        for cob, entries in self._tpdos[axis]:
            self.network.send_message(cob, b"".join(store[i][s] for i, s in entries))

    def _tpdo_layout(self, axis: int) -> list[tuple[int, list[tuple[int, int]]]]:
        out = []
        for n in range(1, 5):
            cob_id = self._raw(axis, 0x1800 + n - 1, 1)
            if cob_id & 0x80000000 or self._raw(axis, 0x1800 + n - 1, 2) != 1:
                continue  # not valid, or not "on every SYNC" (the only type the twin sends)
            entries = [(i, s) for i, s, _ in self._mapping(axis, 0x1A00 + n - 1)]
            for i, s in entries:  # every mapped value must be in the store to be sent
                if s not in self.nodes[axis].data_store.get(i, {}):
                    self._set(axis, i, s, self.nodes[axis].get_data(i, s))
            out.append((cob_id & 0x7FF, entries))
        return out

    # --- the object dictionary ---------------------------------------------------------

    def _mapping(self, axis: int, index: int) -> list[tuple[int, int, int]]:
        if (axis, index) not in self._layouts:
            count = self._raw(axis, index, 0)
            entries = [self._raw(axis, index, k) for k in range(1, count + 1)]
            self._layouts[(axis, index)] = [(e >> 16, (e >> 8) & 0xFF, e & 0xFF) for e in entries]
        return self._layouts[(axis, index)]

    def _raw(self, axis: int, index: int, sub: int) -> int:
        node = self.nodes[axis]
        od = variable(node.object_dictionary, index, sub)
        return int(od.decode_raw(node.get_data(index, sub)))

    def _set(self, axis: int, index: int, sub: int, value: int | str | bytes) -> None:
        node = self.nodes[axis]
        od = self._vars[axis].get((index, sub))
        if od is None:
            od = self._vars[axis][(index, sub)] = variable(node.object_dictionary, index, sub)
        raw = value if isinstance(value, bytes) else od.encode_raw(value)
        node.data_store.setdefault(index, {})[sub] = raw

    def _cycles_per_sync(self) -> int:
        """Control cycles in one interpolation period (0x60C2: value x 10^index s)."""
        if self._cps is None:
            value = self._raw(0, 0x60C2, 1)
            exponent = self._raw(0, 0x60C2, 2)
            period_s = value * 10.0**exponent
            self._cps = max(1, round(period_s * self.sim.control_rate_hz))
        return self._cps
