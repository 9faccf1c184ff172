"""The controller's ErrorIDs and what they mean (fact sheet: dobot-tcp-v4.md, "Error IDs").

A reply's ErrorID 0 means "accepted"; anything else becomes a `ProtocolError` that carries the id, its documented
meaning and the command that caused it, so a log line says what the controller objected to.
"""

from __future__ import annotations

from stack.core.errors import EStopEngaged, ProtocolError

OK = 0
EXECUTION_FAILED = -1
IN_ERROR_STATE = -2
ESTOP_PRESSED = -3
POWERED_OFF = -4
SCRIPT_RUNNING = -5
JOG_AXIS_MISMATCH = -6
SCRIPT_PAUSED = -7
LICENCE_EXPIRED = -8
UNKNOWN_COMMAND = -10000
WRONG_PARAMETER_COUNT = -20000

MEANINGS = {
    OK: "OK",
    EXECUTION_FAILED: "execution failed",
    IN_ERROR_STATE: "robot in error state",
    ESTOP_PRESSED: "e-stop pressed",
    POWERED_OFF: "powered off",
    SCRIPT_RUNNING: "script running",
    JOG_AXIS_MISMATCH: "MoveJog axis does not match coordinate type",
    SCRIPT_PAUSED: "script paused",
    LICENCE_EXPIRED: "licence expired",
    UNKNOWN_COMMAND: "unknown command",
    WRONG_PARAMETER_COUNT: "wrong number of parameters",
}

# Parameter errors: base - n names parameter n (1-based) of its kind.
PARAMETER_ERRORS = {
    -30000: "type error, required parameter",
    -40000: "range error, required parameter",
    -50000: "type error, optional parameter",
    -60000: "range error, optional parameter",
}
REQUIRED_TYPE, REQUIRED_RANGE, OPTIONAL_TYPE, OPTIONAL_RANGE = -30000, -40000, -50000, -60000


def parameter_error(base: int, n: int) -> int:
    """The ErrorID for parameter `n` (1-based) of kind `base` (REQUIRED_TYPE, REQUIRED_RANGE, ...)."""
    if base not in PARAMETER_ERRORS or not 1 <= n <= 9999:
        raise ValueError(f"no parameter error for base {base}, parameter {n}")
    return base - n


def meaning(error_id: int) -> str:
    """The documented meaning of `error_id`; ids the fact sheet does not list say so."""
    if error_id in MEANINGS:
        return MEANINGS[error_id]
    for base, text in PARAMETER_ERRORS.items():
        if base - 9999 <= error_id < base:
            return f"{text} {base - error_id}"
    return f"undocumented ErrorID {error_id}"


class EStopRefusal(ProtocolError, EStopEngaged):
    """ErrorID -3: the controller refused a command because its e-stop is pressed."""


def raise_for(error_id: int, command: str) -> None:
    """Raise ProtocolError(error_id, meaning, command) unless the controller accepted the command (EStopRefusal for
    -3, so the supervisor knows the arm is e-stopped even before the feedback says so)."""
    if error_id != OK:
        kind = EStopRefusal if error_id == ESTOP_PRESSED else ProtocolError
        raise kind(error_id, meaning(error_id), command)
