"""The drive: its state, power and homing, the emergency stop, and simulator fault injection."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, status

from app.api.deps import OperatorWho, ServicesDep, Viewer, ViewerWho
from app.api.schemas import FaultIn, Problem
from app.drive.status_words import drive_status

router = APIRouter(tags=["drive"])
ERRORS = {code: {"model": Problem} for code in (401, 403, 409, 422)}


def _telemetry(services: Any) -> dict[str, Any]:
    telemetry = services.drive.telemetry()
    data: dict[str, Any] = telemetry.to_dict()
    # Latched in the dispatcher, not the drive: enable is refused until POST /drive/reset.
    data["estop_latched_at"] = latched = services.dispatcher.estop_latched_at
    data["status"] = drive_status(telemetry, latched).to_dict()  # in words, with a next step
    return data


@router.post(
    "/estop",
    status_code=status.HTTP_202_ACCEPTED,
    summary="Emergency stop: accepted in every state, from any authenticated client",
    responses=ERRORS,
)
def emergency_stop(services: ServicesDep, who: ViewerWho) -> dict[str, Any]:
    # Deliberately open to the viewer role: whoever can see the robot may stop it.
    services.dispatcher.emergency_stop()
    services.findings.store.record_action(who.name, "estop", "drive")  # after: stop first
    return {"accepted": True, "drive": _telemetry(services)}


@router.get("/drive", summary="Drive state, position, cable lengths, tensions", responses=ERRORS)
def drive_state(services: ServicesDep, _: Viewer) -> dict[str, Any]:
    return _telemetry(services)


# The drive's commands go through the dispatcher: it refuses enable and home during a run
# and serialises every command with a dispatch and with its loop.
@router.post("/drive/enable",
             summary="Power the winches (switch on, enable operation); refused during a run",
             responses=ERRORS)  # fmt: skip
def enable(services: ServicesDep, who: OperatorWho) -> dict[str, Any]:
    services.dispatcher.enable()
    services.findings.store.record_action(who.name, "drive.enable", "drive")
    return _telemetry(services)


@router.post("/drive/disable",
             summary="Remove power (brakes hold); during a run, abort it and disable at rest",
             responses=ERRORS)  # fmt: skip
def disable(services: ServicesDep, who: OperatorWho) -> dict[str, Any]:
    services.dispatcher.disable()
    services.findings.store.record_action(who.name, "drive.disable", "drive")
    return _telemetry(services)


@router.post("/drive/home",
             summary="Set the measured lengths to the home pose's; refused during a run",
             responses=ERRORS)  # fmt: skip
def home(services: ServicesDep, who: OperatorWho) -> dict[str, Any]:
    services.dispatcher.home()
    services.findings.store.record_action(who.name, "drive.home", "drive")
    return _telemetry(services)


@router.post("/drive/reset",
             summary="Acknowledge a latched emergency stop, or reset a fault (then enable)",
             responses=ERRORS)  # fmt: skip
def reset(services: ServicesDep, who: OperatorWho) -> dict[str, Any]:
    services.dispatcher.fault_reset()
    services.findings.store.record_action(who.name, "drive.reset", "drive")
    return _telemetry(services)


@router.post("/drive/sim/faults", summary="Inject a fault into the simulated drive",
             responses=ERRORS)  # fmt: skip
def inject_fault(body: FaultIn, services: ServicesDep, who: OperatorWho) -> dict[str, Any]:
    services.drive.inject_fault(body.kind)
    services.findings.store.record_action(who.name, "drive.fault", "drive", {"kind": body.kind})
    return _telemetry(services)
