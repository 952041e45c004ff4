"""The CiA 402 drive state machine: states, controlword commands, allowed transitions.

    switch_on_disabled --shutdown--> ready_to_switch_on --switch_on--> switched_on
    switched_on --enable_operation--> operation_enabled --quick_stop--> quick_stop_active
    quick_stop_active --enable_operation--> operation_enabled       (transition 16)
    operation_enabled --disable_operation--> switched_on --shutdown--> ready_to_switch_on
    any powered state --disable_voltage--> switch_on_disabled       (the brakes engage)
    any state --fault detected--> fault_reaction_active --reaction done--> fault
    fault --fault_reset--> switch_on_disabled

Numbers in brackets in the messages are the transition numbers of CiA 402 (IEC 61800-7-201).
"""

from __future__ import annotations

from enum import StrEnum

from app.drive.errors import DriveStateError


class DriveState(StrEnum):
    """The states of the CiA 402 power drive state machine ("not ready to switch on" is
    passed through at power-up and never observed)."""

    SWITCH_ON_DISABLED = "switch_on_disabled"
    READY_TO_SWITCH_ON = "ready_to_switch_on"
    SWITCHED_ON = "switched_on"
    OPERATION_ENABLED = "operation_enabled"
    QUICK_STOP_ACTIVE = "quick_stop_active"
    FAULT_REACTION_ACTIVE = "fault_reaction_active"
    FAULT = "fault"


class Command(StrEnum):
    """Controlword commands of CiA 402."""

    SHUTDOWN = "shutdown"
    SWITCH_ON = "switch_on"
    ENABLE_OPERATION = "enable_operation"
    DISABLE_OPERATION = "disable_operation"
    DISABLE_VOLTAGE = "disable_voltage"
    QUICK_STOP = "quick_stop"
    FAULT_RESET = "fault_reset"


S, C = DriveState, Command

# (state, command) -> (next state, CiA 402 transition number)
TRANSITIONS: dict[tuple[DriveState, Command], tuple[DriveState, int]] = {
    (S.SWITCH_ON_DISABLED, C.SHUTDOWN): (S.READY_TO_SWITCH_ON, 2),
    (S.READY_TO_SWITCH_ON, C.SWITCH_ON): (S.SWITCHED_ON, 3),
    (S.SWITCHED_ON, C.ENABLE_OPERATION): (S.OPERATION_ENABLED, 4),
    (S.OPERATION_ENABLED, C.DISABLE_OPERATION): (S.SWITCHED_ON, 5),
    (S.SWITCHED_ON, C.SHUTDOWN): (S.READY_TO_SWITCH_ON, 6),
    (S.READY_TO_SWITCH_ON, C.DISABLE_VOLTAGE): (S.SWITCH_ON_DISABLED, 7),
    (S.READY_TO_SWITCH_ON, C.QUICK_STOP): (S.SWITCH_ON_DISABLED, 7),
    (S.OPERATION_ENABLED, C.SHUTDOWN): (S.READY_TO_SWITCH_ON, 8),
    (S.OPERATION_ENABLED, C.DISABLE_VOLTAGE): (S.SWITCH_ON_DISABLED, 9),
    (S.SWITCHED_ON, C.DISABLE_VOLTAGE): (S.SWITCH_ON_DISABLED, 10),
    (S.SWITCHED_ON, C.QUICK_STOP): (S.SWITCH_ON_DISABLED, 10),
    (S.OPERATION_ENABLED, C.QUICK_STOP): (S.QUICK_STOP_ACTIVE, 11),
    (S.QUICK_STOP_ACTIVE, C.DISABLE_VOLTAGE): (S.SWITCH_ON_DISABLED, 12),
    (S.FAULT, C.FAULT_RESET): (S.SWITCH_ON_DISABLED, 15),
    (S.QUICK_STOP_ACTIVE, C.ENABLE_OPERATION): (S.OPERATION_ENABLED, 16),
}

# The motor holds the cable under position control; in every other state the brake holds it.
POWERED = frozenset({S.OPERATION_ENABLED, S.QUICK_STOP_ACTIVE, S.FAULT_REACTION_ACTIVE})

# The shortest command sequence from a state to operation_enabled.
ENABLE_PATH: dict[DriveState, tuple[Command, ...]] = {
    S.SWITCH_ON_DISABLED: (C.SHUTDOWN, C.SWITCH_ON, C.ENABLE_OPERATION),
    S.READY_TO_SWITCH_ON: (C.SWITCH_ON, C.ENABLE_OPERATION),
    S.SWITCHED_ON: (C.ENABLE_OPERATION,),
    S.QUICK_STOP_ACTIVE: (C.ENABLE_OPERATION,),
    S.OPERATION_ENABLED: (),
}


def next_state(state: DriveState, command: Command) -> tuple[DriveState, int]:
    """The state after ``command`` and the transition number; DriveStateError when not allowed."""
    try:
        return TRANSITIONS[(state, command)]
    except KeyError:
        allowed = sorted(str(c) for (s, c) in TRANSITIONS if s is state)
        hint = f"allowed in {state}: {', '.join(allowed)}" if allowed else "no command is allowed"
        if state is S.FAULT_REACTION_ACTIVE:
            hint = "wait for the fault reaction to finish, then reset the fault"
        raise DriveStateError(
            f"the drive cannot {command} while {state} ({hint})",
            drive_state=str(state),
            command=str(command),
        ) from None
