"""Task experts: success over seeds, demonstration lengths and the step limit they imply, and what an episode costs.

Runs every task's scripted expert through the real path (ChunkExecutor -> SafetySupervisor -> TwinDriver) on
`--seeds` seeded resets, no cameras. Prints per task: successes, lengths in action steps (25 Hz), the step limit
B = min(600, 20 ceil(Q95 / 20)) of those lengths, robot time as a multiple of wall time, and the wall cost per action
step; then the per-tick cost of the task judge (monitors + tracker), which runs in the loop as an observer.
Asserts nothing. This is also the documented run of every expert (the tests run R1, R2, R3, T1 and T7).

    python benchmarks/bench_tasks.py [--seeds 2] [--tasks R1,R3]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from sim.demos import step_limit  # noqa: E402
from sim.experts.rollout import run_expert  # noqa: E402
from sim.tasks import TASK_NAMES, make_task  # noqa: E402
from stack.description import arm_spec  # noqa: E402


def judge_cost(task: str, ticks: int = 2000) -> float:
    """Microseconds per TaskEpisode.update (contact snapshot + every monitor + tracker), physics stepped between."""
    spec = make_task(task)
    twin = spec.build_twin(arm_spec("nova5"))
    episode = spec.reset(twin, 0)
    spent = 0.0
    for k in range(ticks):
        twin.step_to((k + 1) * 0.008)
        start = time.perf_counter()
        episode.update()
        spent += time.perf_counter() - start
    return spent / ticks * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=2, help="seeded episodes per task (default 2)")
    parser.add_argument("--tasks", default=",".join(TASK_NAMES), help="comma-separated tasks (default: all)")
    args = parser.parse_args()
    tasks = args.tasks.split(",")
    print(f"load average at start: {os.getloadavg()[0]:.2f} (1 min), {os.cpu_count()} CPUs")
    rows = []
    with tqdm(total=len(tasks) * args.seeds, desc="expert episodes", unit="episode") as bar:
        for task in tasks:
            runs = []
            for seed in range(args.seeds):
                runs.append(run_expert(task, seed))
                bar.update()
            rows.append((task, runs))
    print(f"{'task':5} {'success':>8} {'len min/med/max':>16} {'B':>5} {'x real time':>12} {'ms/step':>8}")
    for task, runs in rows:
        lengths = [r.length for r in runs]
        ok = sum(r.success for r in runs)
        robot, wall = sum(r.duration_s for r in runs), sum(r.wall_s for r in runs)
        print(f"{task:5} {ok:>4}/{len(runs):<3} {min(lengths):>5}/{int(np.median(lengths)):>4}/{max(lengths):<5} "
              f"{step_limit(lengths):>5} {robot / wall:>12.1f} {wall / sum(lengths) * 1e3:>8.2f}")
        for r in runs:
            if not r.success:
                print(f"      seed {r.seed} FAILED: {r.violation}")
    for task in ("R2", "T7"):
        print(f"task judge per servo tick ({task}): {judge_cost(task):.1f} us")
    print(f"load average at end: {os.getloadavg()[0]:.2f} (1 min)")


if __name__ == "__main__":
    main()
