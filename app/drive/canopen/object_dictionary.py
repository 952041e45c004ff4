"""The drive's object dictionary: the EDS in this folder, the objects the link cannot do
without, and the PDO layout both ends use.

Units on the bus: positions and lengths in micrometres (INTEGER32), speeds in um/s,
decelerations in um/s^2, tension in 0.1 N (INTEGER16).
"""

from __future__ import annotations

from pathlib import Path

import canopen
from canopen.objectdictionary import ObjectDictionary, ODArray, ODRecord, ODVariable

from app.drive.canopen.errors import CanopenConfigError
from app.drive.motion import Motion

EDS_PATH = Path(__file__).with_name("cdpr_winch.eds")

# Every object the twin and the master use: without one of them the link cannot work.
REQUIRED: dict[int, str] = {
    0x1000: "device type",
    0x1001: "error register",
    0x1017: "producer heartbeat time",
    0x1018: "identity object",
    0x1400: "RPDO1 communication parameter",
    0x1401: "RPDO2 communication parameter",
    0x1600: "RPDO1 mapping parameter",
    0x1601: "RPDO2 mapping parameter",
    0x1800: "TPDO1 communication parameter",
    0x1801: "TPDO2 communication parameter",
    0x1802: "TPDO3 communication parameter",
    0x1803: "TPDO4 communication parameter",
    0x1A00: "TPDO1 mapping parameter",
    0x1A01: "TPDO2 mapping parameter",
    0x1A02: "TPDO3 mapping parameter",
    0x1A03: "TPDO4 mapping parameter",
    0x2010: "cable tension",
    0x2011: "reference source",
    0x2012: "setpoint sequence",
    0x2013: "buffered setpoints",
    0x2014: "control rate",
    0x2020: "last fault message",
    0x2021: "last refusal",
    0x603F: "error code",
    0x6040: "controlword",
    0x6041: "statusword",
    0x6060: "modes of operation",
    0x6061: "modes of operation display",
    0x6064: "position actual value",
    0x606C: "velocity actual value",
    0x6085: "quick stop deceleration",
    0x6098: "homing method",
    0x60C1: "interpolation data record",
    0x60C2: "interpolation time period",
    0x60E4: "additional position actual value",
    0x60F4: "following error actual value",
}

# (index, subindex, bits) per PDO; RPDOs are event driven (type 255), TPDOs go on every SYNC.
RPDO_MAP: dict[int, tuple[tuple[int, int, int], ...]] = {
    1: ((0x6040, 0, 16), (0x6060, 0, 8)),
    2: ((0x60C1, 1, 32),),
}
TPDO_MAP: dict[int, tuple[tuple[int, int, int], ...]] = {
    1: ((0x6041, 0, 16), (0x6061, 0, 8), (0x2011, 0, 8), (0x2010, 0, 16)),
    2: ((0x6064, 0, 32), (0x606C, 0, 32)),
    3: ((0x60F4, 0, 32), (0x2012, 0, 32)),
    4: ((0x60E4, 1, 32), (0x2013, 0, 16)),
}
RPDO_COB_BASE = {1: 0x200, 2: 0x300}
TPDO_COB_BASE = {1: 0x180, 2: 0x280, 3: 0x380, 4: 0x480}

# 0x2011 reference source: where the drive's position reference came from in the last cycle.
# The order is the object's encoding (0..4): never reorder it.
MOTIONS: tuple[Motion, ...] = (
    Motion.HOLD,
    Motion.STREAM,
    Motion.EXTRAPOLATE,
    Motion.RAMP,
    Motion.BRAKE,
)

UM_PER_MM = 1000.0
DECI_N_PER_N = 10.0


def load_dictionary(path: Path | str = EDS_PATH, node_id: int | None = None) -> ObjectDictionary:
    """The EDS at ``path`` as an object dictionary; CanopenConfigError in words when it cannot
    be read or lacks an object of REQUIRED."""
    path = Path(path)
    try:
        od = canopen.import_od(str(path), node_id)
    except FileNotFoundError:
        raise CanopenConfigError(f"the EDS file {path} does not exist") from None
    except Exception as exc:  # configparser and python-canopen raise many kinds
        raise CanopenConfigError(f"the EDS file {path} cannot be read: {exc}") from None
    missing = [f"0x{i:04X} {name}" for i, name in REQUIRED.items() if i not in od]
    if missing:
        raise CanopenConfigError(
            f"the EDS file {path} lacks {len(missing)} object(s) the CiA 402 link needs: "
            + ", ".join(missing)
        )
    for pdo in (*RPDO_MAP.values(), *TPDO_MAP.values()):
        for index, sub, _bits in pdo:
            entry = variable(od, index, sub)
            if not entry.pdo_mappable:
                raise CanopenConfigError(
                    f"the EDS file {path} does not allow 0x{index:04X}:{sub:02X} "
                    f"({entry.name}) in a PDO, but the link maps it"
                )
    return od


def variable(od: ObjectDictionary, index: int, sub: int = 0) -> ODVariable:
    obj = od[index]
    if isinstance(obj, ODRecord | ODArray):
        entry = obj[sub]
        assert isinstance(entry, ODVariable)
        return entry
    assert isinstance(obj, ODVariable)
    return obj
