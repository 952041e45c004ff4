"""CiA 402 words on the bus: the statusword of each state, the controlword of each command.

Statusword bits: 0 ready to switch on, 1 switched on, 2 operation enabled, 3 fault, 4 voltage
enabled, 5 quick stop (0 = active), 6 switch on disabled, 10 target reached, 12 in
interpolated position mode "ip mode active" (in homing mode: homing attained).
Controlword bits: 0 switch on, 1 enable voltage, 2 quick stop (0 = active), 3 enable operation,
4 "enable ip mode" (in homing mode: homing operation start), 7 fault reset (rising edge), 8 halt.
"""

from __future__ import annotations

from app.drive.state_machine import Command, DriveState

S, C = DriveState, Command

MODE_HOMING = 6
MODE_INTERPOLATED_POSITION = 7
HOMING_ON_CURRENT_POSITION = 37  # CiA 402 homing method 37: the present position is home

CW_IP_ENABLE = 1 << 4  # also "homing operation start" in homing mode
CW_FAULT_RESET = 1 << 7
CW_HALT = 1 << 8
SW_VOLTAGE_ENABLED = 1 << 4
SW_REMOTE = 1 << 9
SW_TARGET_REACHED = 1 << 10
SW_IP_MODE_ACTIVE = 1 << 12

STATUSWORD: dict[DriveState, int] = {
    S.SWITCH_ON_DISABLED: 0x0040,
    S.READY_TO_SWITCH_ON: 0x0021,
    S.SWITCHED_ON: 0x0023,
    S.OPERATION_ENABLED: 0x0027,
    S.QUICK_STOP_ACTIVE: 0x0007,
    S.FAULT_REACTION_ACTIVE: 0x000F,
    S.FAULT: 0x0008,
}

# (mask, value) pairs of CiA 402 table 30, most specific first.
_DECODE: tuple[tuple[int, int, DriveState], ...] = (
    (0x4F, 0x40, S.SWITCH_ON_DISABLED),
    (0x4F, 0x0F, S.FAULT_REACTION_ACTIVE),
    (0x4F, 0x08, S.FAULT),
    (0x6F, 0x21, S.READY_TO_SWITCH_ON),
    (0x6F, 0x23, S.SWITCHED_ON),
    (0x6F, 0x27, S.OPERATION_ENABLED),
    (0x6F, 0x07, S.QUICK_STOP_ACTIVE),
)

# The controlword of each command (bits 0..3 and 7); bits 4 and 8 are added by the caller.
CONTROLWORD: dict[Command, int] = {
    C.SHUTDOWN: 0x0006,
    C.SWITCH_ON: 0x0007,
    C.ENABLE_OPERATION: 0x000F,
    C.DISABLE_OPERATION: 0x0007,
    C.DISABLE_VOLTAGE: 0x0000,
    C.QUICK_STOP: 0x0002,
    C.FAULT_RESET: 0x0080,
}


def statusword(state: DriveState) -> int:
    return STATUSWORD[state] | SW_REMOTE


def state_of(word: int) -> DriveState:
    """The drive state a statusword reports; ValueError for a word of no state."""
    for mask, value, state in _DECODE:
        if word & mask == value:
            return state
    raise ValueError(f"statusword 0x{word:04X} names no CiA 402 state")


def command_of(word: int, state: DriveState) -> Command | None:
    """The state machine command a controlword asks of a drive in ``state`` (None: none).

    0x07 is "switch on" from ready_to_switch_on and "disable operation" from
    operation_enabled: the bits are the same, the state tells them apart.
    """
    if not word & 0x02:
        return C.DISABLE_VOLTAGE
    if not word & 0x04:
        return C.QUICK_STOP
    low = word & 0x0F
    if low in (0x06, 0x0E):
        return C.SHUTDOWN
    if low == 0x07:
        return C.DISABLE_OPERATION if state is S.OPERATION_ENABLED else C.SWITCH_ON
    if low == 0x0F:
        return C.ENABLE_OPERATION
    return None
