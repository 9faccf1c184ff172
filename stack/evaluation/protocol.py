"""The protocol: every (task, variant, train seed, eval seed, trial) episode, run in lockstep groups on parallel
workers, each result appended to `episodes.jsonl` as it arrives; a rerun skips the episodes already there.

Episode seeds: eval seed e, trial k -> seed + 1000 e + k, the same for every variant and train seed (so all methods
face the same layouts; `--episodes N --seed S` is eval seed 0, trials 0..N-1: seeds S..S+N-1, as before).
A record's key holds everything that decides its outcome (checkpoint, step limit, arm), so changing one of them
reruns the episode instead of reusing a stale result.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path

from stack.core.errors import StackError
from stack.core.settings import require
from stack.evaluation.variants import checkpoint_for, variant

SEEDS_PER_EVAL_SEED = 1000


@dataclass(frozen=True)
class ProtocolConfig:
    tasks: tuple[str, ...]
    variants: tuple[str, ...] = ("actmem", "base")
    train_seeds: int = 1
    eval_seeds: int = 1
    trials: int = 20
    seed: int = 1000
    step_limit: int = 0  # 0: each checkpoint's B
    arm: str = "nova5"
    workers: int = 2
    lockstep: int = 8  # episodes per lockstep group (one batched policy call per round)
    out: Path = Path("runs/eval")
    checkpoint_dir: Path | None = None
    checkpoint: Path | None = None  # one explicit ActMem checkpoint: train seed 0 of every task
    image_size: tuple[int, int] | None = None

    def __post_init__(self):
        require(len(self.tasks) > 0, "--task", "no task given", "pass --task R3 (or several)")
        require(len(self.variants) > 0, "--variants", "no variant given", "pass --variants actmem base")
        for name, value, low in (("--train-seeds", self.train_seeds, 1), ("--eval-seeds", self.eval_seeds, 1),
                                 ("--trials", self.trials, 1), ("--workers", self.workers, 1),
                                 ("--lockstep", self.lockstep, 1)):
            require(isinstance(value, int) and value >= low, name, f"must be an integer >= {low}, got {value!r}",
                    f"use e.g. {max(low, 3)}")
        require(self.trials <= SEEDS_PER_EVAL_SEED, "--trials", f"at most {SEEDS_PER_EVAL_SEED}, got {self.trials}",
                "use more --eval-seeds")
        require(self.step_limit >= 0, "--step-limit", f"must be >= 0, got {self.step_limit}", "use 0 (the B of each "
                "checkpoint)")
        for v in self.variants:
            variant(v)


@dataclass(frozen=True)
class Job:
    task: str
    variant: str
    train_seed: int
    eval_seed: int
    trial: int
    seed: int
    checkpoint: str
    step_limit: int
    arm: str

    @property
    def key(self) -> str:
        return "|".join(str(x) for x in (self.task, self.variant, self.train_seed, self.eval_seed, self.trial,
                                          self.seed, self.checkpoint, self.step_limit, self.arm))


@dataclass(frozen=True)
class Shard:
    """Episodes of one policy, run in lockstep in one worker."""

    jobs: tuple[Job, ...]
    base_only: bool
    image_size: tuple[int, int] | None = None
    sink: str | None = None  # episodes.jsonl the worker appends each record to as its episode ends (local workers)


def plan(config: ProtocolConfig) -> list[Job]:
    """Every episode of the protocol; refuses up front (naming the checkpoint to train) if one is missing."""
    jobs = []
    for task in config.tasks:
        for name in config.variants:
            for k in range(config.train_seeds):
                path = checkpoint_for(config.checkpoint_dir, task, variant(name), k, config.checkpoint)
                for e in range(config.eval_seeds):
                    for trial in range(config.trials):
                        seed = config.seed + SEEDS_PER_EVAL_SEED * e + trial
                        jobs.append(Job(task, name, k, e, trial, seed, str(path), config.step_limit, config.arm))
    return jobs


def shards(jobs: Iterable[Job], size: int, image_size=None) -> list[Shard]:
    groups: dict[tuple, list[Job]] = {}
    for job in jobs:
        groups.setdefault((job.task, job.variant, job.train_seed), []).append(job)
    out = []
    for group in groups.values():
        for i in range(0, len(group), size):
            out.append(Shard(tuple(group[i:i + size]), variant(group[0].variant).base_only, image_size))
    return out


class ResultStore:
    """episodes.jsonl: one JSON record per finished episode, appended (and fsync'ed) as each episode ends."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.path = folder / "episodes.jsonl"
        folder.mkdir(parents=True, exist_ok=True)

    def records(self) -> list[dict]:
        if not self.path.is_file():
            return []
        out = []
        for line in self.path.read_text().splitlines():
            try:
                out.append(json.loads(line))
            except ValueError:  # a line cut short by a crash: that episode is simply run again
                continue
        return out

    def done(self) -> set[str]:
        return {r["key"] for r in self.records() if "key" in r}

    def append(self, records: Iterable[dict]) -> None:
        with self.path.open("a") as f:
            for record in records:
                f.write(json.dumps(record, default=list) + "\n")
            f.flush()
            os.fsync(f.fileno())


# --- the worker side ----------------------------------------------------------------------------------------------
_POLICIES: dict[tuple[str, bool, str], object] = {}  # per worker process: each checkpoint loaded once


def _policy(job: Job, base_only: bool):
    from stack.policy_setup import load_policy, pin_policy_threads

    key = (job.checkpoint, base_only, job.task)
    if key not in _POLICIES:
        pin_policy_threads()
        _POLICIES[key] = load_policy(job.checkpoint, job.task, base_only=base_only)
    return _POLICIES[key]


def run_config(job: Job, policy, base_only: bool, image_size=None):
    """The main job's RunConfig for one evaluation episode (as stack.evaluate's one-at-a-time loop builds it)."""
    from stack.config import PolicyRunConfig, RunConfig
    from stack.core.settings import from_dict
    from stack.description import arm_spec
    from stack.policy_episode import image_view

    limit = policy.step_limit(job.step_limit)
    run = PolicyRunConfig(source="policy", task=job.task, checkpoint=Path(job.checkpoint), base_only=base_only,
                          step_limit=limit, image_size=image_size)
    own_view = image_view(policy, arm_spec(job.arm), image_size) is not None
    return from_dict(RunConfig, {
        "robot": "sim", "arm": job.arm, "seed": job.seed, "policy": run,
        "cameras": {"enabled": policy.obs_mode == "images" and not own_view}, "log": {"enabled": False},
        "loop": {"max_duration_s": max(60.0, limit / policy.runner.action_rate_hz + 5.0)}})


def math_kernels() -> str:
    """The torch build and CPU vector kernels this process runs policies with. An evaluation repeats exactly on one
    machine, but AVX2 and AVX-512 kernels round differently and a closed loop amplifies it (docs/evaluation.md)."""
    import torch

    return f"torch {torch.__version__}, {torch.backends.cpu.get_cpu_capability()}"


def record(job: Job, outcome, wall_s: float) -> dict:
    base = {"key": job.key, "task": job.task, "variant": job.variant, "train_seed": job.train_seed,
            "eval_seed": job.eval_seed, "trial": job.trial, "seed": job.seed, "checkpoint": job.checkpoint,
            "arm": job.arm, "wall_s": round(wall_s, 3), "kernels": math_kernels()}
    if isinstance(outcome, BaseException):
        return base | {"policy": variant(job.variant).label, "success": False, "score": 0.0,
                       "error": f"seed {job.seed}: {type(outcome).__name__}: {outcome}",
                       "stopped_by": type(outcome).__name__}
    return base | {k: v for k, v in outcome.__dict__.items() if k not in base} | {"error": None, "stopped_by": None}


def run_shard(shard: Shard) -> list[dict]:
    """Worker entry: the shard's episodes in lockstep on one loaded policy; one record per episode."""
    from stack.evaluation.lockstep import run_lockstep
    from stack.run import run_episode

    start = time.perf_counter()
    first = shard.jobs[0]
    try:
        policy = _policy(first, shard.base_only)
        configs = [run_config(job, policy, shard.base_only, shard.image_size) for job in shard.jobs]
    except StackError as err:
        return [record(job, err, 0.0) for job in shard.jobs]
    sink = ResultStore(Path(shard.sink).parent) if shard.sink else None

    def episode(p, job: Job, config) -> dict:
        began = time.perf_counter()
        try:
            out = record(job, run_episode(config, p).task, time.perf_counter() - began)
        except StackError as err:
            out = record(job, err, time.perf_counter() - began)
        if sink is not None:
            sink.append([out])  # one line per episode, as it ends (O_APPEND: workers' lines do not interleave)
        return out

    return run_lockstep(policy, [lambda p, j=j, c=c: episode(p, j, c) for j, c in zip(shard.jobs, configs)])


# --- the driver side ----------------------------------------------------------------------------------------------
Backend = Callable[[list[Shard], Callable[[list[dict]], None]], None]  # runs shards, hands each result on


def process_backend(workers: int) -> Backend:
    """Local worker processes (the default); one worker runs inline."""

    def run(todo: list[Shard], deliver: Callable[[list[dict]], None]) -> None:
        if workers == 1 or len(todo) <= 1:
            for shard in todo:
                deliver(run_shard(shard))
            return
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        context = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=context) as pool:
            for future in as_completed([pool.submit(run_shard, shard) for shard in todo]):
                deliver(future.result())

    return run


@dataclass
class ProtocolRun:
    records: list[dict]  # this plan's, previous runs' included
    ran: int  # episodes run now
    skipped: int  # episodes found done
    wall_s: float
    jobs: list[Job] = field(default_factory=list)
    held: set[tuple[str, str]] = field(default_factory=set)  # (task, variant) of every episode in the folder


def run_protocol(config: ProtocolConfig, backend: Backend | None = None, progress: bool = False) -> ProtocolRun:
    from tqdm import tqdm

    start = time.perf_counter()
    jobs = plan(config)
    store = ResultStore(config.out)
    done = store.done()
    todo = [job for job in jobs if job.key not in done]
    bar = tqdm(total=len(todo), desc="evaluate", unit="episode", disable=not progress)

    local = backend is None  # local workers write each episode's line themselves; a cluster's come back here

    def deliver(records: list[dict]) -> None:
        if not local:
            store.append(records)
        bar.update(len(records))

    # Longest tasks first, so the last worker is not left alone with a long shard.
    work = sorted(shards(todo, config.lockstep, config.image_size), key=lambda s: -len(s.jobs))
    if local:
        work = [replace(s, sink=str(store.path)) for s in work]
    (backend or process_backend(config.workers))(work, deliver)
    bar.close()
    keys = {job.key for job in jobs}
    stored = store.records()
    latest = {r["key"]: r for r in stored if r.get("key") in keys}
    ordered = [latest[job.key] for job in jobs if job.key in latest]
    held = {(r["task"], r["variant"]) for r in stored if "task" in r and "variant" in r}
    return ProtocolRun(ordered, len(todo), len(jobs) - len(todo), time.perf_counter() - start, jobs, held)
