"""The policy the main job and the evaluation run: a checkpoint loaded into a PolicyRunner, checked against the task.

A checkpoint trained on a `sim.demos` set carries that set's task, instruction, step limit B and action rate in its
meta (policies/train.py); they are checked here, so a checkpoint for another task, or one that holds no plug-in when
ActMem is asked for, is refused with what to do instead. The shipped checkpoints, one per task (R3 the default), live in
policies/checkpoints/ (how they were made: docs/default-policy.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

import policies
from policies import PolicyError, PolicyRunner
from policies.checkpoint import load_checkpoint
from stack.core.errors import ConfigError

CHECKPOINTS = Path(policies.__file__).resolve().parent / "checkpoints"
# each has policies/checkpoints/<task>_lowdim.pt
SHIPPED_TASKS = ("R1", "R2", "R3", "R4", "T1", "T2", "T3", "T4", "T5", "T6", "T7", "T8", "T9", "T10")
DEFAULT_CHECKPOINTS = {task: CHECKPOINTS / f"{task.lower()}_lowdim.pt" for task in SHIPPED_TASKS}


# The default policy is fastest on one torch thread (dispatch costs more than the work at its size), and a second
# thread fights the servo loop for the other core: measured on 2 cores with a training job beside it, the default
# episode took 37 s with torch's default threads and 2.6 s with one.
POLICY_THREADS = 1


def pin_policy_threads() -> None:
    """Entry points call this before running a policy (a process-wide torch setting)."""
    torch.set_num_threads(POLICY_THREADS)


def default_checkpoint(task: str) -> Path:
    if task not in DEFAULT_CHECKPOINTS:
        raise ConfigError("policy.checkpoint", f"no checkpoint ships for task {task!r} (only for "
                          f"{sorted(DEFAULT_CHECKPOINTS)})", "train one (docs/default-policy.md) and pass --checkpoint")
    return DEFAULT_CHECKPOINTS[task]


@dataclass(frozen=True, eq=False)
class LoadedPolicy:
    runner: PolicyRunner
    path: Path
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return "ActMem" if self.runner.plugin is not None else "base (memoryless)"

    @property
    def obs_mode(self) -> str:
        return self.runner.base.cfg.obs_mode

    def step_limit(self, override: int = 0) -> int:
        """B in action steps: `override` if > 0, else the checkpoint's (its demonstration set's)."""
        if override > 0:
            return override
        limit = self.meta.get("step_limit")
        if not isinstance(limit, int) or limit < 1:
            raise ConfigError("policy.step_limit", f"{self.path} records no step limit (it was not trained on a "
                              "sim.demos set)", "pass --step-limit B (action steps)")
        return limit

    def describe(self) -> str:
        r = self.runner
        return (f"{self.name} from {self.path} ({r.base.cfg.obs_mode}, H={r.horizon}, s={r.exec_steps} at "
                f"{r.action_rate_hz:g} Hz)")


def load_policy(path: Path | str | None, task: str, *, base_only: bool = False, seed: int = 0) -> LoadedPolicy:
    """Load `path` (None: the task's shipped checkpoint) for `task`; base_only runs the memoryless base alone."""
    path = Path(path) if path is not None else default_checkpoint(task)
    try:
        loaded = load_checkpoint(path)
    except PolicyError as err:
        raise ConfigError("policy.checkpoint", str(err), "pass --checkpoint with a file written by "
                          "`python -m policies.train` (docs/default-policy.md regenerates the default)") from None
    meta = dict(loaded.meta)
    tasks = meta.get("tasks")  # a multi-task checkpoint: the run's task picks its instruction and step limit
    if isinstance(tasks, dict):
        if task not in tasks:
            raise ConfigError("policy.task", f"{path} was trained on tasks {sorted(tasks)}, not {task!r}",
                              f"pass --task with one of {sorted(tasks)}, or a checkpoint trained on {task}")
        meta.update(task=task, **tasks[task])
    trained_on = meta.get("task")
    if trained_on is not None and trained_on != task:
        raise ConfigError("policy.task", f"{path} was trained on task {trained_on!r}, not {task!r}",
                          f"pass --task {trained_on} or a checkpoint trained on {task}")
    if loaded.plugin is None and not base_only:
        raise ConfigError("policy.base_only", f"{path} holds only a base, no ActMem plug-in",
                          "pass --base-only, or a plug-in checkpoint (`python -m policies.train --stage plugin`)")
    plugin = None if base_only else loaded.plugin
    return LoadedPolicy(PolicyRunner(loaded.base, loaded.norm, plugin, seed=seed), path, meta)


def check_instruction(policy: LoadedPolicy, instruction: str) -> None:
    """The task's instruction must be the one the checkpoint was trained with (the tokens are its words)."""
    trained = policy.meta.get("instruction")
    if trained is not None and trained != instruction:
        raise ConfigError("policy.checkpoint", f"{policy.path} was trained with the instruction {trained!r}, the "
                          f"task now says {instruction!r}", "retrain on demonstrations of the current task")


def check_arm(policy: LoadedPolicy, arm: str) -> None:
    """Joint-space actions only mean something on the arm they were recorded on (Nova 5 and Nova 2 differ)."""
    trained = policy.meta.get("arm")
    if trained is not None and trained != arm:
        raise ConfigError("arm", f"{policy.path} was trained on {trained} demonstrations, not {arm}: its joint "
                          "targets would put another arm somewhere else", f"pass --arm {trained}, or a checkpoint "
                          f"trained on {arm} demonstrations (python -m sim.demos --arm {arm})")
