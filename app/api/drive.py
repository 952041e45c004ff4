"""The drive: its state, power and homing, the emergency stop, and simulator fault injection."""

from __future__ import annotations

from typing import Any

import anyio
from fastapi import APIRouter, status
from fastapi.concurrency import run_in_threadpool

from app.api.deps import OperatorWho, ServicesDep, Viewer, ViewerWho
from app.api.drive_models import DriveOut, EstopAccepted
from app.api.schemas import FaultIn, Problem
from app.drive.errors import FaultInjectionUnsupportedError
from app.drive.protocol import Drive
from app.drive.status_words import drive_status
from app.services import Services

router = APIRouter(tags=["drive"])
_ESTOP_THREADS = anyio.CapacityLimiter(2)  # the emergency stop never queues behind requests
ERRORS: dict[int | str, dict[str, Any]] = {
    code: {"model": Problem} for code in (401, 403, 409, 422)
}


def _answer(services: Services) -> DriveOut:
    drive: Drive = services.drive
    # The link first: once it says a new link is up, the telemetry read after is the new
    # drive's (a new link's telemetry is set before its start is counted).
    link = services.dispatcher.link.info()
    backend = drive.backend()
    telemetry = drive.telemetry()
    # Latched in the dispatcher, not the drive: enable is refused until POST /drive/reset.
    latched: str | None = services.dispatcher.estop_latched_at
    status = drive_status(telemetry, latched)
    return DriveOut.answer(telemetry, latched, status, backend, link)


@router.post(
    "/estop",
    status_code=status.HTTP_202_ACCEPTED,
    summary="Emergency stop: accepted in every state, from any authenticated client",
    responses=ERRORS,
)
async def emergency_stop(services: ServicesDep, who: ViewerWho) -> EstopAccepted:
    # Deliberately open to the viewer role: whoever can see the robot may stop it.
    # On threads of its own: the request threads may all be busy (32 clients planning
    # held them for 0.35-0.53 s before the stop reached the drive, docs/crash_restart.md).
    await anyio.to_thread.run_sync(services.dispatcher.emergency_stop, limiter=_ESTOP_THREADS)
    # After: stop first.
    await run_in_threadpool(services.findings.store.record_action, who.name, "estop", "drive")
    return EstopAccepted(accepted=True, drive=await run_in_threadpool(_answer, services))


@router.get(
    "/drive",
    summary="Drive state, position, cable lengths, tensions, and which drive it is",
    responses=ERRORS,
)
def get_drive(services: ServicesDep, _: Viewer) -> DriveOut:
    return _answer(services)


# The drive's commands go through the dispatcher: it refuses enable and home during a run
# and serialises every command with a dispatch and with its loop.
@router.post("/drive/enable",
             summary="Power the winches (switch on, enable operation); refused during a run",
             responses=ERRORS)  # fmt: skip
def enable_drive(services: ServicesDep, who: OperatorWho) -> DriveOut:
    services.dispatcher.enable()
    services.findings.store.record_action(who.name, "drive.enable", "drive")
    return _answer(services)


@router.post("/drive/disable",
             summary="Remove power (brakes hold); during a run, abort it and disable at rest",
             responses=ERRORS)  # fmt: skip
def disable_drive(services: ServicesDep, who: OperatorWho) -> DriveOut:
    services.dispatcher.disable()
    services.findings.store.record_action(who.name, "drive.disable", "drive")
    return _answer(services)


@router.post("/drive/home",
             summary="Set the measured lengths to the home pose's; refused during a run",
             responses=ERRORS)  # fmt: skip
def home_drive(services: ServicesDep, who: OperatorWho) -> DriveOut:
    services.dispatcher.home()
    services.findings.store.record_action(who.name, "drive.home", "drive")
    return _answer(services)


@router.post("/drive/reset",
             summary="Acknowledge a latched emergency stop, or reset a fault (then enable)",
             responses=ERRORS)  # fmt: skip
def reset_drive(services: ServicesDep, who: OperatorWho) -> DriveOut:
    services.dispatcher.fault_reset()
    services.findings.store.record_action(who.name, "drive.reset", "drive")
    return _answer(services)


@router.post("/drive/sim/faults",
             summary="Inject a fault into the simulator (the simulated drive or the CANopen "
                     "drive twin); 409 on a drive that has no simulator behind it",
             responses=ERRORS)  # fmt: skip
def inject_drive_fault(body: FaultIn, services: ServicesDep, who: OperatorWho) -> DriveOut:
    drive: Drive = services.drive
    injector = drive.fault_injector
    if injector is None:
        backend = drive.backend()
        raise FaultInjectionUnsupportedError(
            f"this console drives {backend.description}: there is no simulator behind it to "
            "inject a fault into (faults are injected with CDPR_DRIVE=simulated, or canopen "
            "on the virtual interface, where the drive twin answers)",
            backend=backend.kind,
        )
    injector.inject_fault(body.kind)
    services.findings.store.record_action(who.name, "drive.fault", "drive", {"kind": body.kind})
    return _answer(services)
