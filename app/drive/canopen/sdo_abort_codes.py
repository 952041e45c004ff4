"""The CiA 301 SDO abort codes this link sends or may receive, in words."""

from __future__ import annotations

# CiA 301 v4.2, table 22 (the codes a drive answers with when it refuses a transfer).
SDO_ABORT_WORDS: dict[int, str] = {
    0x05030000: "toggle bit not alternated",
    0x05040000: "SDO protocol timed out",
    0x05040001: "client/server command specifier not valid or unknown",
    0x05040005: "out of memory",
    0x06010000: "unsupported access to an object",
    0x06010001: "attempt to read a write only object",
    0x06010002: "attempt to write a read only object",
    0x06020000: "object does not exist in the object dictionary",
    0x06040041: "object cannot be mapped to the PDO",
    0x06040042: "the number and length of the objects to be mapped would exceed the PDO length",
    0x06040043: "general parameter incompatibility",
    0x06040047: "general internal incompatibility in the device",
    0x06060000: "access failed due to a hardware error",
    0x06070010: "data type does not match, length of service parameter does not match",
    0x06090011: "sub-index does not exist",
    0x06090030: "invalid value for parameter",
    0x06090031: "value of parameter written too high",
    0x06090032: "value of parameter written too low",
    0x08000000: "general error",
    0x08000020: "data cannot be transferred or stored to the application",
    0x08000021: "data cannot be transferred or stored to the application because of local control",
    0x08000022: "data cannot be transferred or stored to the application because of the present "
    "device state",
    0x08000023: "object dictionary dynamic generation fails or no object dictionary is present",
    0x08000024: "no data available",
}

DEVICE_STATE = 0x08000022
VALUE_INVALID = 0x06090030
VALUE_TOO_LOW = 0x06090032


def abort_words(code: int) -> str:
    """'SDO abort 0x08000022 (data cannot be ... present device state)'."""
    words = SDO_ABORT_WORDS.get(code, "an abort code this console does not know")
    return f"SDO abort 0x{code:08X} ({words})"
