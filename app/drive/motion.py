"""Where the drive's position reference comes from in a cycle: the ``Motion`` of a drive.

Every drive reports it (``DriveTelemetry.motion``, ``DriveTrace.motion``), the simulator
from its reference generator, a CANopen drive from object 0x2011 of its twin or drive:

    hold         the last reference, held (no stream, or the stream ended)
    stream       setpoints from the setpoint buffer, one per cycle
    extrapolate  the buffer ran dry while a stream was open: the drive continues along the
                 current straight line, waiting for the stream (app/drive/reference.py)
    ramp         a stop: decelerating to rest along the current line, then hold
    brake        the motors are off or cannot follow: the brakes hold the drums

The values are the strings the telemetry JSON and the run record have always carried.
"""

from __future__ import annotations

from enum import StrEnum


class Motion(StrEnum):
    HOLD = "hold"
    STREAM = "stream"
    EXTRAPOLATE = "extrapolate"
    RAMP = "ramp"
    BRAKE = "brake"


# A drive that stands still under this reference is not moving the platform by itself.
STILL = frozenset({Motion.HOLD, Motion.BRAKE})
