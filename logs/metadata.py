"""Episode metadata written into every log: what ran (task, robot, config) and with which software."""

from __future__ import annotations

import datetime
import importlib.metadata
import platform
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from logs.config import RecordingError
from stack.core import defaults
from stack.core.settings import require

_PACKAGES = ("nova-stack", "numpy", "mujoco", "pin", "ruckig", "mink", "torch", "mcap", "protobuf",
             "foxglove-schemas-protobuf", "opencv-python-headless")


@dataclass(frozen=True)
class EpisodeInfo:
    """Written as the `episode` metadata record; `config_json` also as the `config.json` attachment."""

    robot: str  # which driver: sim, nova, ...
    arm: str  # nova5 or nova2
    servo_rate_hz: float
    task: str = "scripted_motion"
    instruction: str = ""
    action_rate_hz: float = defaults.ACTION_RATE_HZ
    cameras: tuple[str, ...] = ()
    config_json: str = "{}"
    replay_of: str = ""  # the log this run replays, if any

    def __post_init__(self):
        require(self.servo_rate_hz > 0, "episode.servo_rate_hz", f"must be > 0, got {self.servo_rate_hz}", "use 125")
        require(self.action_rate_hz >= 0, "episode.action_rate_hz", f"must be >= 0, got {self.action_rate_hz}",
                "use 20")

    def as_metadata(self) -> dict[str, str]:
        now = datetime.datetime.now(datetime.timezone.utc)
        return {
            "robot": self.robot, "arm": self.arm, "task": self.task, "instruction": self.instruction,
            "servo_rate_hz": repr(float(self.servo_rate_hz)), "action_rate_hz": repr(float(self.action_rate_hz)),
            "cameras": ",".join(self.cameras), "replay_of": self.replay_of,
            "started_utc": now.isoformat(timespec="milliseconds"),
        }


def utc_stamp() -> str:
    """A file-name-safe UTC timestamp, e.g. 20250101T120000.123Z."""
    now = datetime.datetime.now(datetime.timezone.utc)
    return now.strftime("%Y%m%dT%H%M%S.") + f"{now.microsecond // 1000:03d}Z"


def new_log_path(directory: Path | str, robot: str) -> Path:
    """<directory>/<UTC time>_<robot>/episode.mcap in a folder this call created, so two runs starting in the same
    millisecond (two processes) never share one: the folder is claimed by mkdir, which only one of them wins."""
    base = Path(directory) / f"{utc_stamp()}_{robot}"
    folder, n = base, 1
    while True:
        try:
            base.parent.mkdir(parents=True, exist_ok=True)
            folder.mkdir()
            return folder / "episode.mcap"
        except FileExistsError:
            if not base.parent.is_dir():
                raise RecordingError(f"cannot create the log folder in {base.parent}: it is not a folder; pass a "
                                     "writable --log-dir") from None
            folder, n = base.with_name(f"{base.name}-{n}"), n + 1
        except OSError as err:
            raise RecordingError(f"cannot create the log folder {folder}: {err}; pass a writable --log-dir") from None


def software_versions() -> dict[str, str]:
    """Package versions, plus the CPU vector kernels torch chose: AVX2 and AVX-512 round differently and a closed
    loop amplifies it, so a policy's replay on another machine needs both to repeat (docs/evaluation.md)."""
    versions = {"python": platform.python_version(), "platform": platform.platform()}
    torch = sys.modules.get("torch")  # only a policy loads it; importing it here would cost every log ~1 s
    versions["torch_cpu_kernels"] = torch.backends.cpu.get_cpu_capability() if torch else "torch not loaded"
    for package in _PACKAGES:
        try:
            versions[package] = importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            versions[package] = "not installed"
    root = Path(__file__).resolve().parents[1]
    if (root / ".git").exists():
        try:
            commit = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                                    timeout=5)
            versions["git_commit"] = commit.stdout.strip() or "unknown"
        except (OSError, subprocess.SubprocessError):
            versions["git_commit"] = "unknown"
    return versions
