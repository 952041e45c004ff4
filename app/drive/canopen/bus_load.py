"""How much of a CAN bus the cyclic traffic takes, from frame sizes.

A classic CAN frame with an 11-bit identifier and n data bytes is 44 + 8 n bits plus the
3-bit interframe space; bit stuffing adds at most one bit in four of the 34 + 8 n stuffed
bits. The load is counted with the worst-case stuffing, so a period that passes here passes
on the wire.
"""

from __future__ import annotations

import math

from app.drive.canopen.errors import CanopenConfigError
from app.drive.canopen.object_dictionary import RPDO_MAP, TPDO_MAP

BITRATE_BIT_S = 1_000_000
MAX_LOAD = 0.6  # leave room for SDO, EMCY and heartbeats, and for a real bus's retries


def frame_bits(data_bytes: int) -> int:
    """Worst-case length on the wire of one frame with ``data_bytes`` bytes."""
    return 47 + 8 * data_bytes + (34 + 8 * data_bytes - 1) // 4


def pdo_bytes(pdo: tuple[tuple[int, int, int], ...]) -> int:
    return sum(bits for _, _, bits in pdo) // 8


def cycle_bits(axes: int) -> int:
    """Bits per cycle: one SYNC, and per axis one interpolation point (RPDO2) and all TPDOs.
    RPDO1 (controlword) goes only when a command changes, and is not cyclic."""
    per_axis = frame_bits(pdo_bytes(RPDO_MAP[2])) + sum(
        frame_bits(pdo_bytes(p)) for p in TPDO_MAP.values()
    )
    return frame_bits(0) + axes * per_axis


def heartbeat_bits_s(axes: int, heartbeat_ms: int) -> float:
    return axes * frame_bits(1) * 1000.0 / heartbeat_ms if heartbeat_ms > 0 else 0.0


def bus_load(
    cycle_period_ms: float, axes: int = 2, heartbeat_ms: int = 100, bitrate: int = BITRATE_BIT_S
) -> float:
    """The fraction of the bus the cyclic traffic and the heartbeats take."""
    bits_s = cycle_bits(axes) * 1000.0 / cycle_period_ms + heartbeat_bits_s(axes, heartbeat_ms)
    return bits_s / bitrate


def check_cycle_period(cycle_period_ms: float, axes: int = 2, heartbeat_ms: int = 100) -> float:
    """The bus load of ``cycle_period_ms``; CanopenConfigError in words when the bus cannot
    carry it."""
    if not (math.isfinite(cycle_period_ms) and cycle_period_ms > 0):
        raise CanopenConfigError(
            f"the cycle period must be a positive number of ms, got {cycle_period_ms}"
        )
    load = bus_load(cycle_period_ms, axes, heartbeat_ms)
    if load > MAX_LOAD:
        shortest = (
            cycle_bits(axes)
            * 1000.0
            / (MAX_LOAD * BITRATE_BIT_S - heartbeat_bits_s(axes, heartbeat_ms))
        )
        raise CanopenConfigError(
            f"a cycle period of {cycle_period_ms:g} ms needs {load:.0%} of a 1 Mbit/s bus for "
            f"{axes} axes ({cycle_bits(axes)} bits a cycle, worst-case bit stuffing), above the "
            f"{MAX_LOAD:.0%} this link allows: use at least {math.ceil(shortest * 10) / 10:g} ms"
        )
    return load
