"""The flags of `python -m stack.run` (the shared vocabulary, stack.core.cli) and how they map onto RunConfig."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from logs.live import add_live_flags
from stack.config import RunConfig
from stack.core import cli, defaults
from stack.core.errors import ConfigError
from stack.core.settings import from_dict, load_toml

EXAMPLES = (
    "python -m stack.run --robot sim                       # the ActMem policy on R3, on the twin; a log in runs/",
    "python -m stack.run --robot sim --video r3.mp4 --seed 3",
    "python -m stack.run --robot nova --host 127.0.0.1     # the emulator: python -m sim.nova_controller",
    "python -m stack.run --robot nova --source policy --checkpoint r3_images.pt --camera head=http://127.0.0.1:8080/"
    "head.mjpg --camera wrist=http://127.0.0.1:8080/wrist.mjpg --rtc",
    "python -m stack.run --robot can --can-interface virtual --can-log can.log   # CiA 402 joints on a virtual bus",
)


_DEFAULT = RunConfig()  # the help states the config's own defaults


def build_parser() -> argparse.ArgumentParser:
    parser = cli.parser(
        "python -m stack.run",
        "Run one episode of the Nova stack through the safety supervisor: on the MuJoCo twin the ActMem policy on a "
        "task (default R3, the shipped checkpoint), or a scripted motion (the default on a real arm). Exit 0 when "
        "the episode ran to its end, whatever the task's outcome; 1 when it was cut short or failed; 2 for a bad "
        "setting; 130 on Ctrl-C.", EXAMPLES)
    cli.add_robot(parser, default=None, default_note="sim")
    cli.add_arm(parser, default=None, default_note=defaults.ARM)
    cli.add_nova_address(parser, from_config=True)
    cli.add_can(parser)
    parser.add_argument("--source", choices=["policy", "scripted"], default=None,
                        help="what makes the chunks: policy = the ActMem policy on a task (default on the twin); "
                        "scripted = the scripted motion (default with --robot nova, where the policy needs an "
                        "image-mode checkpoint and its cameras: --camera head=URL --camera wrist=URL)")
    parser.add_argument("--task", help="--source policy: the task (default R3; docs/tasks.md)")
    parser.add_argument("--checkpoint", type=Path, metavar="PATH",
                        help="--source policy: policy checkpoint (default: the task's, policies/checkpoints/)")
    parser.add_argument("--base-only", action="store_true",
                        help="--source policy: run the checkpoint's memoryless base alone (the paper's baseline)")
    parser.add_argument("--step-limit", type=int, metavar="B",
                        help="--source policy: action steps the episode lasts (default: the checkpoint's B)")
    parser.add_argument("--policy-server", metavar="ws://HOST:PORT",
                        help="--source policy: ask a policy server (python -m policies.serve, openpi's protocol) for "
                        "the chunks instead of running a checkpoint here")
    parser.add_argument("--policy-api-key", metavar="KEY", help="--policy-server: the server's API key")
    parser.add_argument("--policy-timeout", type=float, metavar="S",
                        help="--policy-server: a reply later than this stops the arm, naming the server (default 2 s)")
    parser.add_argument("--inference-delay", type=float, metavar="MS",
                        help="on the twin: model an inference delay, each chunk arriving MS ms after it was asked for "
                        "(docs/realtime.md)")
    parser.add_argument("--rtc", action="store_true",
                        help="real-time chunking: guide each chunk toward the one still running (docs/realtime.md)")
    cli.add_config(parser)
    cli.add_seed(parser, default=None, default_note="0")
    parser.add_argument("--servo-rate", type=float, metavar="HZ",
                        help=f"servo loop rate (default {defaults.SERVO_RATE_HZ:g} Hz)")
    parser.add_argument("--max-duration", type=float, metavar="S",
                        help=f"hard cap on the episode length (default {_DEFAULT.loop.max_duration_s:g} s)")
    parser.add_argument("--no-cameras", action="store_true", help="do not render the head and wrist cameras")
    parser.add_argument("--camera", action="append", metavar="NAME=SOURCE", help="a real camera (with --robot nova): "
                        "a device index, /dev/video path or stream URL, e.g. --camera head=0 --camera "
                        "wrist=http://127.0.0.1:8080/wrist.mjpg (python -m drivers.cameras list)")
    parser.add_argument("--rig", type=Path, metavar="FILE", help="the rig calibration file (python -m calibration.rig):"
                        " the twin's cameras and the logged calibrations follow it")
    parser.add_argument("--camera-rate", type=float, metavar="HZ",
                        help=f"camera frame rate (default {_DEFAULT.cameras.rate_hz:g} Hz)")
    cli.add_image_size(parser, None, "the cameras' frames",
                       default_note=f"{_DEFAULT.cameras.width}x{_DEFAULT.cameras.height}")
    cli.add_log_dir(parser, default=None, default_note=defaults.LOG_DIR)
    parser.add_argument("--no-log", action="store_true", help="do not record the episode to an MCAP log")
    parser.add_argument("--video", type=Path, metavar="FILE.mp4",
                        help="also write the head camera's frames as an mp4, the task's outcome in its last second "
                        "(made from the log: needs the log and the cameras)")
    add_live_flags(parser)
    cli.add_quiet(parser)
    return parser


def config_from_args(args: argparse.Namespace) -> RunConfig:
    """Defaults <- TOML file <- flags, validated by the config dataclasses."""
    config = load_toml(RunConfig, args.config) if args.config else RunConfig()
    top = {k: v for k, v in {"robot": args.robot, "arm": args.arm, "seed": args.seed}.items() if v is not None}
    loop = {k: v for k, v in {"servo_rate_hz": args.servo_rate, "max_duration_s": args.max_duration}.items()
            if v is not None}
    width, height = args.image_size or (None, None)
    cameras = {k: v for k, v in {"rate_hz": args.camera_rate, "enabled": False if args.no_cameras else None,
                                 "width": width, "height": height, "sources": tuple(args.camera or ()) or None,
                                 "rig": str(args.rig) if args.rig else None}.items() if v is not None}
    data = dataclasses.asdict(config)
    data.update(top)
    data["loop"].update(loop)
    data["cameras"].update(cameras)
    data["nova"].update({k: v for k, v in {"host": args.host, "dashboard_port": args.dashboard_port,
                                           "feedback_port": args.feedback_port}.items() if v is not None})
    data["policy"].update({k: v for k, v in {
        "source": args.source, "task": args.task, "checkpoint": str(args.checkpoint) if args.checkpoint else None,
        "base_only": True if args.base_only else None, "step_limit": args.step_limit, "server": args.policy_server,
        "server_api_key": args.policy_api_key, "server_timeout_s": args.policy_timeout}.items() if v is not None})
    data["execution"].update({k: v for k, v in {
        "inference_delay_s": None if args.inference_delay is None else args.inference_delay / 1000.0,
        "realtime_chunking": True if args.rtc else None}.items() if v is not None})
    data["log"].update({k: v for k, v in {"dir": str(args.log_dir) if args.log_dir else None,
                                          "enabled": False if args.no_log else None}.items() if v is not None})
    data["can"].update({k: v for k, v in {"interface": args.can_interface, "channel": args.can_channel,
                                          "log": str(args.can_log) if args.can_log else None}.items() if v is not None})
    if data["robot"] == "can" and args.servo_rate is None and data["loop"]["servo_rate_hz"] == defaults.SERVO_RATE_HZ:
        data["loop"]["servo_rate_hz"] = defaults.CAN_SERVO_RATE_HZ  # CSP drives run 500 Hz unless told otherwise
    if data["can"]["interface"] == "socketcan" and data["can"]["virtual_nodes"] is None:
        data["can"]["pace"] = "wall" if data["can"]["pace"] == "simulated" else data["can"]["pace"]
    config = from_dict(RunConfig, data)
    if args.video is not None:
        if not config.log.enabled:
            raise ConfigError("--video", "the video is made from the episode log's head frames", "drop --no-log")
        if not config.cameras.enabled or config.robot != "sim":
            raise ConfigError("--video", "needs the twin's cameras", "use --robot sim without --no-cameras")
        if args.video.suffix.lower() != ".mp4":
            raise ConfigError("--video", f"{args.video} is not an .mp4 file", "name it e.g. episode.mp4")
    return config
