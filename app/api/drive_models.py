"""Wire models of the drive routes (app/api/drive.py) and the telemetry socket's frames.

Built from the typed values (``DriveTelemetry``, ``DriveStatus``, ``DriveBackend``,
``Snapshot``) by their ``of`` constructors: the JSON is made here, at the edge, and it is
the JSON clients have always read (tests/e2e and static/ read it), with ``backend`` added
to the drive's answers. Cable quantities keep their names as keys: ``{"L2": .., "L3": ..}``.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from app.drive.backend import BackendKind, DriveBackend
from app.drive.faults import Fault, FaultCode
from app.drive.motion import Motion
from app.drive.protocol import DriveTelemetry
from app.drive.state_machine import DriveState
from app.drive.status_words import DriveStatus
from app.link.protocol import LinkInfo
from app.runs.models import RunInfo, RunState
from app.runs.snapshot import Cadence, Snapshot


class _Out(BaseModel):
    model_config = ConfigDict(frozen=True)


def _xy(pair: tuple[float, float] | None) -> list[float] | None:
    return None if pair is None else [pair[0], pair[1]]


class WinchPairOut(_Out):
    """A quantity of the two driven winches, mm or mm/s."""

    L2: float
    L3: float

    @classmethod
    def of(cls, pair: tuple[float, float]) -> WinchPairOut:
        return cls(L2=pair[0], L3=pair[1])


class CableLengthsOut(_Out):
    """All four cable lengths, mm: L1 and L4 as the string pots read them, L2 and L3 from the
    winch encoders."""

    L1: float
    L2: float
    L3: float
    L4: float


class TensionsOut(_Out):
    """The driven cables' tensions, N."""

    T2: float
    T3: float


class DriveFaultOut(_Out):
    """A fault the drive detected, with its CiA 301/402 emergency code and words."""

    code: FaultCode
    emcy_code: str = Field(examples=["0x8611"])
    message: str
    t_s: float
    axis: str | None
    value: float | None
    limit: float | None

    @classmethod
    def of(cls, fault: Fault) -> DriveFaultOut:
        return cls(
            code=fault.code,
            emcy_code=f"0x{fault.emcy_code:04X}",
            message=fault.message,
            t_s=fault.t_s,
            axis=fault.axis,
            value=fault.value,
            limit=fault.limit,
        )


class DriveStatusOut(_Out):
    """The drive's state as an operator reads it: one line of words and the next step."""

    label: str = Field(examples=["Ready, not homed"])
    next_step: str | None = Field(examples=["Home the drive"])
    cia402: str = Field(description="The CiA 402 state's own name, for a tooltip")

    @classmethod
    def of(cls, status: DriveStatus) -> DriveStatusOut:
        return cls(label=status.label, next_step=status.next_step, cia402=status.cia402)


class DriveTelemetryOut(_Out):
    """The drive's state at the end of its last cycle. ``x_mm``/``y_mm`` are where the string
    pots put the platform (null when their readings meet no pose); ``drive_position_mm``
    where the winch encoders put it; ``reference_position_mm`` where the setpoints do."""

    t_s: float
    state: DriveState
    homed: bool
    at_rest: bool
    motion: Motion
    control_rate_hz: float
    quick_stop_decel_mm_s2: float
    setpoint_mm: WinchPairOut
    cable_length_mm: CableLengthsOut
    cable_speed_mm_s: WinchPairOut
    following_error_mm: WinchPairOut
    tension_n: TensionsOut
    x_mm: float | None
    y_mm: float | None
    drive_position_mm: list[float] | None = Field(min_length=2, max_length=2)
    reference_position_mm: list[float] | None = Field(min_length=2, max_length=2)
    buffered_setpoints: int
    setpoints_received: int
    fault: DriveFaultOut | None
    stop_reason: str | None
    injected_faults: list[str]

    @classmethod
    def fields_of(cls, t: DriveTelemetry) -> dict[str, object]:
        pos = t.position_mm
        l1, l2, l3, l4 = t.cable_length_mm
        return {
            "t_s": t.t_s,
            "state": t.state,
            "homed": t.homed,
            "at_rest": t.at_rest,
            "motion": t.motion,
            "control_rate_hz": t.control_rate_hz,
            "quick_stop_decel_mm_s2": t.quick_stop_decel_mm_s2,
            "setpoint_mm": WinchPairOut.of(t.setpoint_mm),
            "cable_length_mm": CableLengthsOut(L1=l1, L2=l2, L3=l3, L4=l4),
            "cable_speed_mm_s": WinchPairOut.of(t.cable_speed_mm_s),
            "following_error_mm": WinchPairOut.of(t.following_error_mm),
            "tension_n": TensionsOut(T2=t.tension_n[0], T3=t.tension_n[1]),
            "x_mm": None if pos is None else pos[0],
            "y_mm": None if pos is None else pos[1],
            "drive_position_mm": _xy(t.drive_position_mm),
            "reference_position_mm": _xy(t.reference_position_mm),
            "buffered_setpoints": t.buffered_setpoints,
            "setpoints_received": t.setpoints_received,
            "fault": None if t.fault is None else DriveFaultOut.of(t.fault),
            "stop_reason": t.stop_reason,
            "injected_faults": list(t.injected_faults),
        }

    @classmethod
    def of(cls, telemetry: DriveTelemetry) -> DriveTelemetryOut:
        return cls.model_validate(cls.fields_of(telemetry))


class CanNodeOut(_Out):
    node_id: int = Field(ge=1, le=127)
    axis: str = Field(description="The cable its winch drives", examples=["L2"])
    nmt_state: str = Field(description="NMT state from its heartbeat", examples=["OPERATIONAL"])


class DriveBackendOut(_Out):
    """Which drive the console runs: the simulator, or CiA 402 drives on a CAN bus."""

    kind: BackendKind
    description: str
    fault_injection: bool = Field(description="Whether POST /drive/sim/faults can act on it")
    interface: str | None = Field(description="python-can interface (canopen only)")
    channel: str | None
    cycle_period_ms: float | None = Field(description="The SYNC period (canopen only)")
    nodes: list[CanNodeOut] = Field(description="One per winch (canopen only)")
    twin: bool = Field(description="The simulator answers on the bus as CiA 402 slaves")

    @classmethod
    def of(cls, backend: DriveBackend) -> DriveBackendOut:
        return cls(
            kind=backend.kind,
            description=backend.description,
            fault_injection=backend.fault_injection,
            interface=backend.interface,
            channel=backend.channel,
            cycle_period_ms=backend.cycle_period_ms,
            nodes=[
                CanNodeOut(node_id=n.node_id, axis=n.axis, nmt_state=n.nmt_state)
                for n in backend.nodes
            ],  # fmt: skip
            twin=backend.twin,
        )


class DriveLinkOut(_Out):
    """Where the drive's cycle runs: a process of its own (the console's default) or the
    console's own thread (tests), and whether it is up (docs/drive.md)."""

    model_config = ConfigDict(frozen=True, from_attributes=True)

    runs_in: Literal["process", "thread"]
    paced: bool = Field(description="The link keeps the wall-clock slots itself")
    pid: int | None = Field(description="The link process's id; null: the console's own thread")
    starts: int = Field(ge=1, description="Link processes started: 1, plus one per restart")
    lost: str | None = Field(description="Why the link is down while it restarts; null: up")


class DriveOut(DriveTelemetryOut):
    """Every drive route's answer: the telemetry, the emergency-stop latch (kept by the
    dispatcher: enable is refused until POST /drive/reset), the state in words, the backend
    and the link that carries its cycle."""

    estop_latched_at: str | None
    status: DriveStatusOut
    backend: DriveBackendOut
    link: DriveLinkOut

    @classmethod
    def answer(
        cls,
        telemetry: DriveTelemetry,
        latched_at: str | None,
        status: DriveStatus,
        backend: DriveBackend,
        link: LinkInfo,
    ) -> DriveOut:
        return cls.model_validate(
            {
                **cls.fields_of(telemetry),
                "estop_latched_at": latched_at,
                "status": DriveStatusOut.of(status),
                "backend": DriveBackendOut.of(backend),
                "link": DriveLinkOut.model_validate(link),
            }
        )


class EstopAccepted(_Out):
    accepted: bool = Field(description="Always true: the stop is accepted in every state")
    drive: DriveOut


class TelemetryRun(_Out):
    """The run that holds the drive, as the telemetry socket sends it."""

    run_id: str
    plan_id: str
    mission_name: str
    state: RunState
    progress: float = Field(ge=0.0, le=1.0)
    created_at: str
    started_at: str | None
    ended_at: str | None
    reason: str | None
    stopping: bool = Field(description="Ended, but the platform is still coming to rest")

    @classmethod
    def of(cls, run: RunInfo) -> TelemetryRun:
        return cls.model_validate(run, from_attributes=True)  # the same fields, by name


class CadenceOut(_Out):
    """How the dispatcher's loop kept pace during runs (app/runs/snapshot.py's Cadence)."""

    run_ticks: int
    buffer_underrun_cycles: int
    max_tick_lag_s: float
    wall_clock_underrun_ticks: int
    wall_clock_starved_s: float
    tick_s: float
    lookahead_s: float

    @classmethod
    def of(cls, cadence: Cadence) -> CadenceOut:
        return cls.model_validate(cadence.to_dict())


class TelemetryFrame(_Out):
    """One frame of ``ws /api/v1/telemetry`` (25 Hz). ``sent_at_s`` (Unix time, s) is added
    to each frame as it is sent; the rest is shared by every subscriber of that instant."""

    at: str
    drive: DriveTelemetryOut
    run_id: str | None
    run_state: RunState | None
    progress: float | None
    run: TelemetryRun | None
    cadence: CadenceOut
    estop_latched_at: str | None
    status: DriveStatusOut

    @classmethod
    def of(cls, snapshot: Snapshot) -> TelemetryFrame:
        run = snapshot.run
        return cls(
            at=snapshot.at,
            drive=DriveTelemetryOut.of(snapshot.drive),
            run_id=snapshot.run_id,
            run_state=snapshot.run_state,
            progress=snapshot.progress,
            run=None if run is None else TelemetryRun.of(run),
            cadence=CadenceOut.of(snapshot.cadence),
            estop_latched_at=snapshot.estop_latched_at,
            status=DriveStatusOut.of(snapshot.status),
        )
