"""One root exception for the stack, and the few kinds a caller handles differently."""

from __future__ import annotations

import sys


class StackError(Exception):
    """Root of every error the stack raises on purpose."""


class InputError(StackError, ValueError):
    """Bad input a person can fix: a setting, a flag, a file. Commands exit 2 for these (DESIGN.md)."""


class ConfigError(InputError):
    """Bad configuration or input: names the field, what was wrong and how to fix it."""

    def __init__(self, field: str, problem: str, fix: str = ""):
        self.field, self.problem, self.fix = field, problem, fix
        message = f"{field}: {problem}"
        super().__init__(f"{message}; fix: {fix}" if fix else message)


class LifecycleError(StackError, RuntimeError):
    """A device was used out of order (for example streaming before enable)."""


class DriverFault(StackError, RuntimeError):
    """The hardware (or its emulator) failed: lost connection, stale feedback, controller error."""


class ProtocolError(DriverFault):
    """The controller answered with an error; carries its ErrorID and the documented meaning."""

    def __init__(self, error_id: int, meaning: str, command: str = ""):
        self.error_id, self.meaning, self.command = error_id, meaning, command
        where = f" to {command}" if command else ""
        super().__init__(f"controller replied ErrorID {error_id}{where}: {meaning}")


class EStopEngaged(DriverFault):
    """The arm's own emergency stop is engaged (its button, a safety input) and its hardware has halted it. The
    supervisor records an e-stop whichever told the stack first: this error or the feedback's robot mode."""


class SafetyStop(StackError, RuntimeError):
    """The safety supervisor stopped the arm; carries the reason."""


class KinematicsError(StackError, ValueError):
    """A kinematic request that cannot be met (for example an unreachable IK target)."""


EXIT_RUNTIME, EXIT_INPUT, EXIT_INTERRUPTED = 1, 2, 130


def exit_status(err: BaseException) -> int:
    """Every command's answer to an error it caught, in one line on stderr: 2 for a bad setting or input (the
    message names the field and the fix), 130 when interrupted (Ctrl-C), 1 for anything else that went wrong."""
    if isinstance(err, KeyboardInterrupt):
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    if isinstance(err, ConfigError):
        print(f"error: {err}", file=sys.stderr)
        return EXIT_INPUT
    print(f"error: {type(err).__name__}: {err}", file=sys.stderr)
    return EXIT_INPUT if isinstance(err, InputError) else EXIT_RUNTIME
