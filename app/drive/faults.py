"""What can go wrong with the drive: the faults it reports and the faults a test can inject.

A ``Fault`` is what the drive detects and reports (its ``code``, an emergency code modelled
on CiA 301/402, and a message in words). A ``FaultKind`` is a cause that the simulator can
inject; ``Disturbance`` is what those causes do to the simulated physics. Injection never
sets a fault directly: the drive has to detect the consequence, as a real one would.

    injected kind      physical cause                         detected as
    following_error    drum of L3 jams                        following_error (0x8611)
    slack_cable        platform propped up by the wall        slack_cable (0xFF01)
    overload           platform snagged, pulled down 300 N    overload (0x8311)
    sensor_dropout     string pot L1 signal lost (reads 0)    sensor_mismatch (0x7320)
    sensor_jump        string pot L4 jumps 25 mm              sensor_mismatch (0x7320)
    stalled_feeder     setpoint frames stop arriving          setpoint_stream_lost (0x8250)
    power_loss         DC link collapses                      power_loss (0x3220)
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

from cdpr_core import GRAVITY_MM_S2, RobotConfig


class FaultKind(StrEnum):
    """Causes the simulator can inject (the REST API exposes these names)."""

    FOLLOWING_ERROR = "following_error"
    SLACK_CABLE = "slack_cable"
    OVERLOAD = "overload"
    SENSOR_DROPOUT = "sensor_dropout"
    SENSOR_JUMP = "sensor_jump"
    STALLED_FEEDER = "stalled_feeder"
    POWER_LOSS = "power_loss"


class FaultCode(StrEnum):
    """What the drive reports."""

    FOLLOWING_ERROR = "following_error"
    SLACK_CABLE = "slack_cable"
    OVERLOAD = "overload"
    SENSOR_MISMATCH = "sensor_mismatch"
    SETPOINT_STREAM_LOST = "setpoint_stream_lost"
    POWER_LOSS = "power_loss"
    CABLE_GEOMETRY = "cable_geometry"
    LINK_LOST = "link_lost"  # a CANopen master lost a drive's heartbeat (app/drive/canopen)


# Emergency codes: CiA 402 / CiA 301 where one exists, 0xFFxx (manufacturer specific) otherwise.
EMCY_CODES: dict[FaultCode, int] = {
    FaultCode.FOLLOWING_ERROR: 0x8611,  # CiA 402: following error
    FaultCode.SLACK_CABLE: 0xFF01,  # manufacturer specific: cable tension below minimum
    FaultCode.OVERLOAD: 0x8311,  # CiA 402: excess torque
    FaultCode.SENSOR_MISMATCH: 0x7320,  # CiA 301: position sensor
    FaultCode.SETPOINT_STREAM_LOST: 0x8250,  # setpoint (RPDO) timeout
    FaultCode.POWER_LOSS: 0x3220,  # CiA 301: DC link undervoltage
    FaultCode.CABLE_GEOMETRY: 0xFF02,  # manufacturer specific: cable lengths meet no pose
    FaultCode.LINK_LOST: 0x8130,  # CiA 301: life guard error or heartbeat error
}

# How the drive reacts (CiA 402 fault reaction option code): "brake" stops the drums where
# they are (a jammed drum or a dead DC link cannot ramp); "ramp" decelerates along the path
# with the quick-stop deceleration first, then switches the power off.
REACTIONS: dict[FaultCode, str] = {
    FaultCode.FOLLOWING_ERROR: "brake",
    FaultCode.SLACK_CABLE: "ramp",
    FaultCode.OVERLOAD: "ramp",
    FaultCode.SENSOR_MISMATCH: "ramp",
    FaultCode.SETPOINT_STREAM_LOST: "ramp",
    FaultCode.POWER_LOSS: "brake",
    FaultCode.CABLE_GEOMETRY: "brake",
    FaultCode.LINK_LOST: "ramp",  # the master asks for a quick stop; the drive's own is unknown
}


@dataclass(frozen=True)
class Fault:
    """A fault the drive detected: what, on which axis, how much against what limit, when."""

    code: FaultCode
    message: str
    t_s: float
    axis: str | None = None
    value: float | None = None
    limit: float | None = None

    @property
    def emcy_code(self) -> int:
        return EMCY_CODES[self.code]

    def to_dict(self) -> dict[str, Any]:
        return {
            "code": str(self.code),
            "emcy_code": f"0x{self.emcy_code:04X}",
            "message": self.message,
            "t_s": self.t_s,
            "axis": self.axis,
            "value": self.value,
            "limit": self.limit,
        }


def parse_kind(kind: str) -> FaultKind:
    """The FaultKind named ``kind``; ValueError listing the valid names otherwise."""
    try:
        return FaultKind(kind)
    except ValueError:
        names = ", ".join(k.value for k in FaultKind)
        raise ValueError(f"unknown fault kind {kind!r}: use one of {names}") from None


# Sizes of the injected causes: each is well beyond its detection limit everywhere in the
# default frame (checked in the tests), so the fault is detected wherever it is injected.
SENSOR_JUMP_MM = 25.0
OVERLOAD_PULL_N = 300.0
SLACK_MARGIN_N = 20.0  # the wall pushes up with the platform's weight plus this


@dataclass(frozen=True)
class Disturbance:
    """What the active injected causes do to the physics, per axis L2, L3 and sensor L1, L4."""

    jammed: tuple[bool, bool] = (False, False)
    external_force_n: tuple[float, float] = (0.0, 0.0)
    sensor_offset_mm: tuple[float, float] = (0.0, 0.0)
    sensor_lost: tuple[bool, bool] = (False, False)
    feeder_stalled: bool = False
    power_lost: bool = False

    def external_accel_mm_s2(self, robot: RobotConfig) -> tuple[float, float]:
        """The external force as the acceleration it is equivalent to in the statics.

        T2 u2 + T3 u3 = m (a + g) - F_p (u1 + u4) - F_ext, so F_ext enters as a - F_ext / m.
        """
        m = robot.platform_mass_kg
        fx, fy = self.external_force_n
        return (-1000.0 * fx / m, -1000.0 * fy / m)


def disturbance_for(kinds: Iterable[FaultKind], robot: RobotConfig) -> Disturbance:
    active = set(kinds)
    force_y = 0.0
    if FaultKind.SLACK_CABLE in active:
        force_y += robot.platform_mass_kg * GRAVITY_MM_S2 / 1000.0 + SLACK_MARGIN_N
    if FaultKind.OVERLOAD in active:
        force_y -= OVERLOAD_PULL_N
    return Disturbance(
        jammed=(False, FaultKind.FOLLOWING_ERROR in active),
        external_force_n=(0.0, force_y),
        sensor_offset_mm=(0.0, SENSOR_JUMP_MM if FaultKind.SENSOR_JUMP in active else 0.0),
        sensor_lost=(FaultKind.SENSOR_DROPOUT in active, False),
        feeder_stalled=FaultKind.STALLED_FEEDER in active,
        power_lost=FaultKind.POWER_LOSS in active,
    )
