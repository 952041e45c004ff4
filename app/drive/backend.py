"""Which drive the console runs, as ``GET /api/v1/drive`` tells it: ``DriveBackend``.

The simulated drive is a Python object in the console; a CANopen drive is two CiA 402
nodes on a bus (``interface``, ``channel``), each with its NMT state as the master last
saw it (heartbeats report it: ``OPERATIONAL``, ``PRE-OPERATIONAL``, ``STOPPED``; a node
whose heartbeat is lost keeps its last state, and the drive's fault says it is lost).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

BackendKind = Literal["simulated", "canopen"]


@dataclass(frozen=True)
class CanNode:
    """One winch drive on the bus."""

    node_id: int  # 1..127
    axis: str  # the cable it winds: "L2" or "L3"
    nmt_state: str


@dataclass(frozen=True)
class DriveBackend:
    kind: BackendKind
    description: str  # in words, for an operator or a log line
    fault_injection: bool  # whether POST /drive/sim/faults can act on it
    interface: str | None = None  # python-can's interface name (canopen only)
    channel: str | None = None
    cycle_period_ms: float | None = None  # the SYNC period
    nodes: tuple[CanNode, ...] = ()
    twin: bool = False  # the drive twin (the simulator as CiA 402 slaves) is on the bus


SIMULATED = DriveBackend(
    kind="simulated",
    description="simulated drive (the winch physics, in software: no hardware)",
    fault_injection=True,
)
