"""The ActMem policy as a chunk source: stack.execution.feeds.ChunkSource around policies.PolicyRunner.

Each query builds a policies.Observation from the measured RobotState (6 joints + gripper, float32) and an injected
observation function for the rest (object poses in the low-dimensional mode, camera frames in the image mode): the
twin supplies it (sim/observations.py), so this module knows nothing about where the world comes from. The blocks
fed back are the executed-action tap's (post-safety approved targets, padded and masked), passed on unchanged; the
runner's act/feed alternation is the executor's request/cut order, and this class checks it too.

The chunk contract (H, s, action rate) is the checkpoint's: a mismatched ExecutionConfig is refused, naming both.

Real-time chunking (execution.realtime_chunking): each query after the first tells the runner how it sits in time
(policies.RealTime): shift = action steps since the previous query, d = the inference delay planned for (the
configured delay, or on the wall clock the slowest of the last five measured queries), beta = rtc_max_guidance.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from stack.core.state import RobotState
from policies import Observation, PolicyError, PolicyRunner, RealTime
from stack.core.world import ObserveFn, WorldView
from stack.core.errors import ConfigError, LifecycleError, StackError
from stack.execution.config import ExecutionConfig
from stack.execution.latency import LatencyModel


class PolicySourceError(StackError, RuntimeError):
    """The policy refused an observation, a block or the call order; the stack's form of a policies.PolicyError."""


def check_chunk_contract(runner: PolicyRunner, execution: ExecutionConfig) -> None:
    """Refuse an execution config whose H, s or action rate differ from the policy's (names both values)."""
    pairs = (("execution.horizon", execution.horizon, runner.horizon, "H, actions per chunk"),
             ("execution.block", execution.block, runner.exec_steps, "s, actions executed per query"),
             ("execution.action_rate_hz", execution.action_rate_hz, runner.action_rate_hz, "the action rate"))
    for name, ours, theirs, what in pairs:
        if abs(float(ours) - float(theirs)) > 1e-9:
            raise ConfigError(name, f"{ours:g} differs from the policy checkpoint's {theirs:g} ({what})",
                              f"set {name} = {theirs:g}, or leave it at its default so the checkpoint's is used")


def execution_for(runner: PolicyRunner, execution: ExecutionConfig) -> ExecutionConfig:
    """The execution settings for `runner`: H, s and the action rate taken from the checkpoint where `execution`
    leaves them at their defaults; a value set on purpose that disagrees is refused (check_chunk_contract)."""
    default = ExecutionConfig()
    derived = {}
    for name, theirs in (("horizon", runner.horizon), ("block", runner.exec_steps),
                         ("action_rate_hz", runner.action_rate_hz)):
        if getattr(execution, name) == getattr(default, name):
            derived[name] = type(getattr(default, name))(theirs)
    lead = execution.request_lead_steps
    if derived.get("block", execution.block) <= lead:
        raise ConfigError("execution.request_lead_steps", f"{lead} is not below the checkpoint's block "
                          f"s = {derived.get('block', execution.block)}", "use a smaller request_lead_steps")
    try:
        result = dataclasses.replace(execution, **derived)
    except ConfigError as err:
        raise ConfigError(err.field, f"{err.problem} (with the checkpoint's H={runner.horizon}, "
                          f"s={runner.exec_steps}, {runner.action_rate_hz:g} Hz)", err.fix) from None
    check_chunk_contract(runner, result)
    return result


class PolicyChunkSource:
    """ChunkSource: next_chunk asks the runner (observation built here), feed_executed hands it the tap's block.

    `step_limit` (action steps, the task's B) ends the episode: the query due at step >= B gets None. The runner
    is reset with `instruction` (and `seed`, for the flow-matching noise) at construction: one source per episode.
    """

    def __init__(self, runner: PolicyRunner, instruction: str, observe: ObserveFn, execution: ExecutionConfig,
                 step_limit: int | None = None, seed: int | None = None, rtc_delay_s: float | None = None):
        """`rtc_delay_s`: None = no real-time chunking (unless execution.realtime_chunking, then the configured
        delay); a value >= 0: plan for that delay; < 0: plan for the measured query times (wall clock)."""
        check_chunk_contract(runner, execution)
        if step_limit is not None and step_limit < 1:
            raise ConfigError("step_limit", f"must be >= 1 action step, got {step_limit}",
                              "use the task's B from its demonstrations (demos.json)")
        self.runner, self.instruction, self.observe = runner, instruction, observe
        self.rate_hz, self.step_limit = execution.action_rate_hz, step_limit
        try:
            runner.reset(instruction, seed)
        except PolicyError as err:
            raise PolicySourceError(f"the policy cannot start the episode: {err}") from err
        self.chunks = 0
        self.query_s: list[float] = []  # wall time of each query (observation + act), for the summary
        self.fed: list[tuple[np.ndarray, np.ndarray]] = []  # every block handed to the runner, as handed
        self.query_t: list[float] = []  # loop time of each query (the blocks are cut there)
        self.end_t: float | None = None  # loop time of the request the step limit refused (the last block's cut)
        self._outstanding = False
        if rtc_delay_s is None and execution.realtime_chunking:
            rtc_delay_s = LatencyModel.from_config(execution).estimate_s()
        self.rtc_delay_s, self.rtc_max_guidance = rtc_delay_s, execution.rtc_max_guidance

    def realtime(self, t: float) -> RealTime | None:
        """The query's place in time for real-time chunking (None: RTC off, or the episode's first query)."""
        if self.rtc_delay_s is None or not self.query_t:
            return None
        delay_s = self.rtc_delay_s if self.rtc_delay_s >= 0 else max(self.query_s[-5:])
        delay = math.ceil(delay_s * self.rate_hz - 1e-9)
        return RealTime(delay, round((t - self.query_t[-1]) * self.rate_hz), self.rtc_max_guidance)

    def next_chunk(self, state: RobotState, t: float) -> np.ndarray | None:
        if self._outstanding:
            raise LifecycleError("next_chunk() twice without feed_executed(): the executed-action tap must feed "
                                 "each block before the next chunk is asked for")
        if self.step_limit is not None and round(t * self.rate_hz) >= self.step_limit:
            self.end_t = t
            return None
        start = time.perf_counter()
        world = self.observe(state)
        try:
            obs = Observation(images=world.images, state=np.append(state.q, state.gripper).astype(np.float32),
                              instruction=self.instruction, objects=world.objects)
            chunk = self.runner.act(obs, self.realtime(t))
        except PolicyError as err:
            raise PolicySourceError(f"the policy refused the query at t = {t:.3f} s: {err}") from err
        self._outstanding = True
        self.chunks += 1
        self.query_s.append(time.perf_counter() - start)
        self.query_t.append(t)
        return chunk

    def feed_executed(self, block: np.ndarray, mask: np.ndarray) -> None:
        if not self._outstanding:
            raise LifecycleError("feed_executed() without an outstanding chunk: one block per chunk")
        try:
            self.runner.feed_executed(block, mask)
        except PolicyError as err:
            raise PolicySourceError(f"the policy refused the executed block: {err}") from err
        self.fed.append((block, mask))
        self._outstanding = False
