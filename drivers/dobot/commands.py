"""Dashboard commands as text: formatting (driver side) and parsing (emulator side), and the unit boundary.

Commands are ASCII `Name(p1,...,pn)` with optional `key=value` parameters; names are case-insensitive. Lists are
written `{a,b,c}` (MovJ's `joint={...}`). Degrees and millimetres exist only here: `joints_to_deg` and friends are
the one place the stack's radians and metres meet the controller's units.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

Value = float | int | str | Sequence[float]


# --- units -------------------------------------------------------------------------------------------------------
def joints_to_deg(q_rad: np.ndarray) -> np.ndarray:
    return np.degrees(np.asarray(q_rad, dtype=float))


def joints_from_deg(q_deg: np.ndarray) -> np.ndarray:
    return np.radians(np.asarray(q_deg, dtype=float))


def pose_to_mm_deg(pose_m_rad: np.ndarray) -> np.ndarray:
    """(x, y, z m; rx, ry, rz rad) -> the controller's (mm; deg)."""
    pose = np.asarray(pose_m_rad, dtype=float)
    return np.concatenate([pose[:3] * 1000.0, np.degrees(pose[3:6])])


def pose_from_mm_deg(pose_mm_deg: np.ndarray) -> np.ndarray:
    pose = np.asarray(pose_mm_deg, dtype=float)
    return np.concatenate([pose[:3] / 1000.0, np.radians(pose[3:6])])


# --- formatting --------------------------------------------------------------------------------------------------
def format_number(x: float | int) -> str:
    """Plain decimal, never exponent notation (the controller's parser expects digits), 6 decimals at most."""
    if isinstance(x, (bool, np.bool_)):
        return str(int(x))
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"cannot send non-finite number {x} to the controller")
    text = f"{x:.6f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _format_value(value: Value) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, (Sequence, np.ndarray)):
        return "{" + ",".join(format_number(v) for v in value) + "}"
    return format_number(value)


def format_command(name: str, *args: Value, **options: Value) -> str:
    """`format_command("ServoJ", *q_deg, t=0.008)` -> "ServoJ(1,2,3,4,5,6,t=0.008)"."""
    parts = [_format_value(a) for a in args] + [f"{k}={_format_value(v)}" for k, v in options.items()]
    return f"{name}({','.join(parts)})"


def servo_j(q_deg: np.ndarray, t: float | None = None, aheadtime: float | None = None,
            gain: float | None = None) -> str:
    """ServoJ(J1..J6[,t=][,aheadtime=][,gain=]) with joints in degrees; unset options are left out."""
    options = {k: v for k, v in (("t", t), ("aheadtime", aheadtime), ("gain", gain)) if v is not None}
    return format_command("ServoJ", *(float(v) for v in q_deg), **options)


# --- parsing (the emulator's side) -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Command:
    """One parsed command: its name as sent, positional values and `key=value` options, all still text."""

    name: str
    args: tuple[str, ...]
    options: tuple[tuple[str, str], ...]
    text: str

    @property
    def key(self) -> str:
        return self.name.lower()


def split_top_level(text: str, sep: str = ",") -> list[str]:
    """Split on `sep` outside braces/brackets/parentheses: "1,{2,3},a=4" -> ["1", "{2,3}", "a=4"]."""
    parts, depth, start = [], 0, 0
    for i, ch in enumerate(text):
        if ch in "{[(":
            depth += 1
        elif ch in "}])":
            depth -= 1
        elif ch == sep and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return [p.strip() for p in parts]


def parse_command(text: str) -> Command | None:
    """Parse `Name(args)`; None when the text is not shaped like a command at all."""
    text = text.strip()
    open_at = text.find("(")
    if open_at <= 0 or not text.endswith(")"):
        return None
    name = text[:open_at].strip()
    if not name.isidentifier():
        return None
    inner = text[open_at + 1 : -1].strip()
    args: list[str] = []
    options: list[tuple[str, str]] = []
    for part in split_top_level(inner) if inner else []:
        key, eq, value = part.partition("=")
        if eq and key.strip().isidentifier() and not key.strip().startswith("{"):
            options.append((key.strip().lower(), value.strip()))
        else:
            args.append(part)
    return Command(name, tuple(args), tuple(options), text)


def parse_list(text: str) -> list[str]:
    """"{1,2,3}" -> ["1", "2", "3"]; raises ValueError when `text` is not a braced list."""
    text = text.strip()
    if not (text.startswith("{") and text.endswith("}")):
        raise ValueError(f"expected a {{...}} list, got {text!r}")
    inner = text[1:-1].strip()
    return split_top_level(inner) if inner else []


class CommandFramer:
    """Splits the dashboard byte stream into command texts: each ends at the ')' closing its first '('.

    Separators between commands (newlines, ';', spaces) are skipped. A line with no '(' at all is passed on as it
    is, so the controller can answer it with "unknown command" instead of waiting forever.
    """

    def __init__(self, max_length: int = 4096):
        self.max_length = max_length
        self._buffer = ""

    def feed(self, data: bytes) -> list[str]:
        self._buffer += data.decode("ascii", errors="replace")
        out = []
        while True:
            self._buffer = self._buffer.lstrip(" \t\r\n;")
            if not self._buffer:
                return out
            end = self._command_end(self._buffer)
            if end is None:
                if len(self._buffer) > self.max_length:  # runaway garbage: answer it, do not grow forever
                    out.append(self._buffer)
                    self._buffer = ""
                return out
            out.append(self._buffer[:end].strip())
            self._buffer = self._buffer[end:]

    @staticmethod
    def _command_end(text: str) -> int | None:
        depth = 0
        for i, ch in enumerate(text):
            if ch == "(":
                depth += 1
            elif ch == ")":
                depth -= 1
                if depth <= 0:
                    return i + 1
            elif ch == "\n" and depth == 0:
                return i  # a whole line without a command shape
        return None
