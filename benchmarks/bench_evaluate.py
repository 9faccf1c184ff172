"""Evaluation throughput: today's one-at-a-time loop (stack.evaluate's `evaluate`, one process, one policy call per
episode query) against the protocol (stack/evaluation/: worker processes, lockstep episodes, one batched policy
call per query round), on the same machine, the same seeds and the same checkpoint, side by side.

Prints episodes/s of each, the speed-up, the successes (they must agree: the same episodes), the CPU seconds per
episode (this process and its workers, user + system: the work itself, which other jobs on the machine inflate far
less than they stretch the wall clock), and the load average before and after (other work on the machine slows
every wall figure; compare the figures of one run only).

    python benchmarks/bench_evaluate.py [--episodes 12] [--task R3] [--workers 2] [--lockstep 12]
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from stack.evaluate import build_parser, evaluate  # noqa: E402
from stack.evaluation.protocol import ProtocolConfig, run_protocol  # noqa: E402
from stack.policy_episode import TaskOutcome  # noqa: E402
from stack.policy_setup import pin_policy_threads  # noqa: E402


def cpu_s() -> float:
    """User + system CPU seconds of this process and its finished children (the protocol's workers)."""
    return sum(u.ru_utime + u.ru_stime for u in (resource.getrusage(resource.RUSAGE_SELF),
                                                  resource.getrusage(resource.RUSAGE_CHILDREN)))


def one_at_a_time(task: str, episodes: int, seed: int) -> tuple[float, dict[str, int]]:
    args = build_parser().parse_args(["--task", task, "--episodes", str(episodes), "--seed", str(seed),
                                      "--no-progress"])
    args.task = args.task[0]
    start = time.perf_counter()
    results = evaluate(args)
    wall = time.perf_counter() - start
    wins = {name: sum(isinstance(o, TaskOutcome) and o.success for o in got) for name, got in results.items()}
    return wall, wins


def protocol(task: str, episodes: int, seed: int, workers: int, lockstep: int) -> tuple[float, dict[str, int]]:
    with tempfile.TemporaryDirectory() as folder:
        config = ProtocolConfig(tasks=(task,), variants=("actmem", "base"), trials=episodes, seed=seed,
                                workers=workers, lockstep=lockstep, out=Path(folder))
        run = run_protocol(config)
    wins: dict[str, int] = {}
    for r in run.records:
        wins[r["policy"]] = wins.get(r["policy"], 0) + bool(r["success"])
    return run.wall_s, wins


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="R3")
    parser.add_argument("--episodes", type=int, default=12, help="episodes per policy (ActMem and base)")
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--lockstep", type=int, default=6)
    args = parser.parse_args()
    pin_policy_threads()
    n = 2 * args.episodes
    print(f"load average before: {os.getloadavg()[0]:.2f} (1 min), {os.cpu_count()} CPUs; {args.task}, "
          f"{args.episodes} episodes per policy (ActMem, base), seeds {args.seed}..")
    rows = []
    for name, run in (("one at a time (1 process)", lambda: one_at_a_time(args.task, args.episodes, args.seed)),
                      (f"lockstep {args.lockstep}, 1 process",
                       lambda: protocol(args.task, args.episodes, args.seed, 1, args.lockstep)),
                      (f"lockstep 1, {args.workers} processes",
                       lambda: protocol(args.task, args.episodes, args.seed, args.workers, 1)),
                      (f"lockstep {args.lockstep}, {args.workers} processes",
                       lambda: protocol(args.task, args.episodes, args.seed, args.workers, args.lockstep))):
        cpu = cpu_s()
        wall, wins = run()
        rows.append((name, wall, cpu_s() - cpu, wins))
    base = n / rows[0][1]
    print(f"{'method':<30} {'wall s':>8} {'episodes/s':>11} {'speed-up':>9} {'CPU s/episode':>14}  successes")
    for name, wall, cpu, wins in rows:
        print(f"{name:<30} {wall:>8.1f} {n / wall:>11.3f} {n / wall / base:>8.2f}x {cpu / n:>14.2f}  {wins}")
    print(f"load average after: {os.getloadavg()[0]:.2f} (1 min)")


if __name__ == "__main__":
    main()
