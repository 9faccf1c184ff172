"""`python -m sim.demos --task R3 --episodes 50 --out DIR`: a demonstration set from the scripted experts.

Each episode is seeded (`--seed` + its index: the reset, the operator's style), runs the expert through the real
path on the twin (ChunkExecutor -> SafetySupervisor -> TwinDriver) and is recorded as a teleop demonstration is:
an MCAP log (logs.recorder) with the executed action = the approved command at every action step, the state,
the object poses and small head/wrist frames. The set is a logs.dataset folder:

  DIR/index.json, DIR/episodes/episode_000000.mcap, ...   the logs (successful episodes only)
  DIR/arrays/episode_000000.npz, ...                       training arrays in the policies/data.py format
  DIR/demos.json                                           task, seeds, lengths, stage marks, failures and the
                                                           step limit B = min(600, 20 * ceil(Q95(lengths) / 20))

Episodes run in parallel worker processes (`--workers`); reruns with the same arguments give the same set.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import shutil
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from stack.core import cli, defaults
from stack.core.errors import ConfigError, StackError
from stack.core.files import write_json_atomic

STEP_LIMIT_CAP = 600  # action steps (the paper's cap)
STEP_LIMIT_ROUND = 20
JPEG_QUALITY = 95  # the demonstration logs' frames; the arrays hold them decoded, so image policies see JPEG'd frames


def step_limit(lengths: list[int] | np.ndarray) -> int:
    """The task-specific step limit B_i = min(600, 20 * ceil(Q_0.95(lengths) / 20)) from demonstration lengths."""
    lengths = np.asarray(lengths, dtype=float)
    if lengths.size == 0:
        raise ConfigError("lengths", "no demonstrations to derive a step limit from", "record at least one episode")
    q95 = float(np.quantile(lengths, 0.95))
    return int(min(STEP_LIMIT_CAP, STEP_LIMIT_ROUND * math.ceil(q95 / STEP_LIMIT_ROUND)))


@dataclass(frozen=True)
class DemoJob:
    task: str
    index: int
    seed: int
    log: str  # where the worker records the episode
    arm: str
    cameras: bool
    width: int
    height: int
    pace: tuple[float, float]


@dataclass(frozen=True)
class DemoResult:
    index: int
    seed: int
    success: bool
    score: float
    violation: str | None
    length: int
    duration_s: float
    wall_s: float
    marks: list[tuple[int, str]]
    events: list[tuple[float, str]]
    error: str = ""


def record_demo(job: DemoJob) -> DemoResult:
    """One episode, recorded to `job.log`. Runs in a worker process (or inline)."""
    from logs.metadata import EpisodeInfo
    from logs.recorder import LogConfig, Recorder
    from sim.experts.rollout import RolloutConfig, run_expert
    from sim.tasks import make_task

    spec = make_task(job.task)
    config = RolloutConfig(arm=job.arm, cameras=job.cameras, image_width=job.width, image_height=job.height,
                           pace=job.pace)
    cameras = defaults.CAMERAS if job.cameras else ()
    info = EpisodeInfo(robot="sim", arm=job.arm, servo_rate_hz=config.servo_rate_hz, task=job.task,
                       instruction=spec.instruction, action_rate_hz=config.execution.action_rate_hz, cameras=cameras,
                       config_json=json.dumps({"seed": job.seed, "rollout": asdict(config)}, default=str))
    # Simulated time: no servo timing to protect, and the workers keep every core busy, so the writer keeps its
    # normal share of the CPU instead of waiting for idle time that never comes (docs/logs.md, writer priority).
    recorder = Recorder(job.log, _arm(job.arm), info,
                        LogConfig(action_rate_hz=0.0, jpeg_quality=JPEG_QUALITY, writer_priority="normal"))
    recorder.start()
    try:
        rollout = run_expert(job.task, job.seed, config, recorder)
    except StackError as err:  # an expert that cannot plan or run: a failed demonstration, reported
        recorder.close({"success": "False", "error": f"{type(err).__name__}: {err}"})
        return DemoResult(job.index, job.seed, False, 0.0, str(err), 0, 0.0, 0.0, [], [], f"{type(err).__name__}")
    except BaseException as err:  # a bug: the log is still finished (readable up to the fault), then it propagates
        recorder.close({"success": "False", "error": f"{type(err).__name__}: {err}"})
        raise
    for t, event in rollout.events:
        recorder.log_event(round(t * 1e9), "info", f"task event {event}", source="task")
    stamps = [round(step * 1e9 / config.execution.action_rate_hz) for step, _ in rollout.marks]
    for stamp, (_, mark) in zip(stamps, rollout.marks):
        recorder.log_event(stamp, "info", f"expert stage {mark}", source="expert")
    recorder.close({"success": str(rollout.success), "score": f"{rollout.score:.4f}", "seed": str(job.seed),
                    "length": str(rollout.length), "violation": rollout.violation or ""})
    return DemoResult(job.index, job.seed, rollout.success, rollout.score, rollout.violation, rollout.length,
                      rollout.duration_s, rollout.wall_s, rollout.marks, rollout.events)


def _arm(name: str):
    from stack.description import arm_spec

    return arm_spec(name)


def build_parser() -> argparse.ArgumentParser:
    from sim.experts.style import StyleRanges
    from sim.tasks import TASK_NAMES

    parser = cli.parser(
        "python -m sim.demos",
        "Record a demonstration set with the scripted expert of one task on the MuJoCo twin (executed actions = the "
        "approved commands at the action rate, as in teleop), and compute the task's step limit from it.",
        ["python -m sim.demos --task R3 --episodes 50 --out runs/demos/r3",
         "python -m sim.demos --task T1 --episodes 4 --out /tmp/t1 --workers 1 --image-size 32x24 --no-progress"])
    parser.add_argument("--task", required=True, help=f"which task: {', '.join(TASK_NAMES)} (docs/tasks.md)")
    parser.add_argument("--episodes", type=int, default=50, metavar="N", help="how many episodes (default 50)")
    cli.add_out(parser, "the dataset folder to create (must not hold one)")
    cli.add_seed(parser, detail="episode i uses seed + i")
    parser.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1), metavar="N",
                        help="parallel worker processes (default: 2, or fewer CPUs)")
    cli.add_arm(parser)
    parser.add_argument("--no-cameras", action="store_true", help="record no camera frames (state and objects only)")
    low, high = StyleRanges().speed
    parser.add_argument("--pace", type=float, nargs=2, default=[low, high], metavar=("LOW", "HIGH"),
                        help=f"the operators' speed range, drawn per episode (default {low:g} {high:g}; e.g. 0.7 1.2 "
                             "adds slower operators: docs/results.md, T6)")
    cli.add_image_size(parser, defaults.DEMO_IMAGE_SIZE,
                       "the camera frames rendered at every action step (the policies' image size)")
    cli.add_quiet(parser)
    cli.add_progress(parser)
    return parser


def _check(args: argparse.Namespace) -> None:
    from sim.experts.rollout import RolloutConfig
    from sim.tasks import make_task
    from stack.description import arm_spec

    make_task(args.task)
    arm_spec(args.arm)
    try:
        RolloutConfig(pace=tuple(args.pace))
    except ConfigError as err:  # the rollout's own rule, named as the flag that sets it
        raise ConfigError("--pace", err.problem, "use e.g. --pace 0.7 1.2") from None
    if args.episodes < 1:
        raise ConfigError("--episodes", f"must be >= 1, got {args.episodes}", "use e.g. 50")
    if args.workers < 1:
        raise ConfigError("--workers", f"must be >= 1, got {args.workers}", "use 1 or 2")
    if (args.out / "index.json").exists() or (args.out / "demos.json").exists():
        raise ConfigError("--out", f"{args.out} already holds a dataset", "pass a new folder (reruns never overwrite)")


def generate(args: argparse.Namespace) -> dict:
    """Record the episodes (in parallel), index the successful ones, build the arrays, write demos.json."""
    from logs.dataset import Dataset

    width, height = args.image_size
    staging = args.out / "staging"
    if staging.exists():  # an interrupted run's logs: none was indexed (no index.json), so start them afresh
        shutil.rmtree(staging)
    staging.mkdir(parents=True)
    jobs = [DemoJob(args.task, i, args.seed + i, str(staging / f"seed_{args.seed + i}.mcap"), args.arm,
                    not args.no_cameras, width, height, tuple(args.pace)) for i in range(args.episodes)]
    start = time.perf_counter()
    results: list[DemoResult] = []
    bar = tqdm(total=len(jobs), desc=f"demos {args.task}", unit="episode", disable=not args.progress)
    try:
        if args.workers == 1:
            for job in jobs:
                results.append(record_demo(job))
                bar.update()
        else:
            with multiprocessing.get_context("spawn").Pool(min(args.workers, len(jobs))) as pool:
                for result in pool.imap(record_demo, jobs):
                    results.append(result)
                    bar.update()
    except BaseException:  # interrupted or failed: leave nothing half-recorded behind to trip the next run
        shutil.rmtree(staging, ignore_errors=True)
        raise
    finally:
        bar.close()
    dataset = Dataset(args.out)
    kept, failed = [], []
    for job, result in zip(jobs, results):
        if not result.success:
            failed.append(result)
            (args.out / "failed").mkdir(exist_ok=True)
            shutil.move(job.log, args.out / "failed" / Path(job.log).name)
            continue
        target = dataset.new_log_path()
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(job.log, target)
        dataset.add(target)
        kept.append(result)
    shutil.rmtree(staging, ignore_errors=True)
    if kept:
        dataset.build_arrays(progress=args.progress)
    lengths = [r.length for r in kept]
    summary = {
        "task": args.task,
        "arm": args.arm,
        "instruction": _instruction(args.task),
        "episodes": len(kept),
        "requested": args.episodes,
        "action_rate_hz": _action_rate(),
        "pace": list(args.pace),
        "step_limit": step_limit(lengths) if lengths else None,
        "lengths": lengths,
        "seeds": [r.seed for r in kept],
        "marks": [r.marks for r in kept],
        "failed": [{"seed": r.seed, "violation": r.violation, "score": r.score, "error": r.error} for r in failed],
        "wall_s": round(time.perf_counter() - start, 2),
        "robot_s": round(sum(r.duration_s for r in kept), 2),
    }
    if not args.no_cameras:
        summary["cameras"] = camera_contract(args.arm, width, height)
    write_json_atomic(args.out / "demos.json", summary, indent=2)  # never half a summary
    return summary


def camera_contract(arm: str, width: int, height: int) -> dict:
    """How the set's frames were made, for an image policy trained on it (the checkpoint's image contract)."""
    spec = _arm(arm)
    return {"cameras": list(spec.cameras), "width": width, "height": height,
            "fovy_deg": {cam: round(math.degrees(spec.camera_fovy(cam)), 6) for cam in spec.cameras},
            "rendered": "every action step", "jpeg_quality": JPEG_QUALITY}


def _instruction(task: str) -> str:
    from sim.tasks import make_task

    return make_task(task).instruction


def _action_rate() -> float:
    from stack.execution.config import ExecutionConfig

    return ExecutionConfig().action_rate_hz


@cli.command(build_parser)
def main(args: argparse.Namespace) -> int:
    _check(args)
    summary = generate(args)
    lengths = summary["lengths"]
    print(f"{summary['task']}: {summary['episodes']}/{summary['requested']} demonstrations in {args.out} "
          f"({summary['robot_s']:.0f} s of robot time in {summary['wall_s']:.0f} s wall)")
    if lengths and not args.quiet:
        print(f"lengths (action steps at {summary['action_rate_hz']:g} Hz): min {min(lengths)}, "
              f"median {int(np.median(lengths))}, max {max(lengths)}; step limit B = {summary['step_limit']}")
    for failure in summary["failed"]:
        print(f"FAILED seed {failure['seed']}: {failure['violation']} (score {failure['score']:.2f}); its log is in "
              f"{args.out / 'failed'}", file=sys.stderr)
    return 0 if not summary["failed"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
