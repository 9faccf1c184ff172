"""What one episode of the main job produced, and the summary `python -m stack.run` prints of it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from logs.recorder import RecordingStats
from safety.supervisor import SafetySupervisor
from stack.config import RunConfig
from stack.execution.stats import ExecutionStats
from stack.loop import LoopReport

if TYPE_CHECKING:
    from stack.policy_episode import TaskOutcome


@dataclass
class EpisodeResult:
    report: LoopReport
    supervisor: SafetySupervisor
    camera_frames: int
    camera_render_s: float
    tracking_error_rad: float  # |measured - last approved| at the end, max over joints
    log: RecordingStats | None = None  # the episode's MCAP log, unless --no-log
    execution: ExecutionStats | None = None  # the chunk executor's figures
    task: TaskOutcome | None = None  # the policy's episode: the task judge's verdict
    policy: str = ""  # which policy made the chunks (empty: the scripted motion)
    source: object = None  # the policy chunk source (what it was asked and fed), None for the scripted motion
    task_note: str = ""  # on a real arm, in task's place: what ran and that the controller judges it


def summarize(config: RunConfig, result: EpisodeResult) -> str:
    r = result.report
    lines = [
        f"robot {config.robot} ({config.arm}): {'finished' if r.finished else 'stopped'} after {r.duration_s:.2f} s "
        f"of robot time in {r.wall_s:.2f} s wall ({r.duration_s / max(r.wall_s, 1e-9):.1f}x real time)"
        + (f" ({r.stopped_by})" if r.stopped_by else "") + _stop_note(result.supervisor),
        f"servo loop: {r.timing.describe()}",
        f"observers (recorder, twin cameras) per tick: p50 {r.observer_timing.work_p50_s * 1e3:.3f} ms, "
        f"max {r.observer_timing.work_max_s * 1e3:.3f} ms",
        _safety_summary(result.supervisor),
        f"final tracking error: {np.degrees(result.tracking_error_rad):.3f} deg"
        if np.isfinite(result.tracking_error_rad) else "final tracking error: not measurable (non-finite feedback)",
    ]
    if result.task is not None or result.task_note:
        lines[1:1] = [f"policy: {result.policy}", result.task.describe() if result.task else result.task_note]
    queries = getattr(result.source, "query_s", None)
    if queries:
        where = ("inline on the servo thread in simulated time: the ticks that query show as overruns above, and the "
                 "twin waits for them" if config.robot == "sim" or (config.robot == "can" and config.can.pace ==
                                                                     "simulated") else "on a worker thread")
        lines.insert(lines.index(f"servo loop: {r.timing.describe()}") + 1,
                     f"policy queries: {len(queries)}, p50 {np.median(queries) * 1e3:.1f} ms, max "
                     f"{max(queries) * 1e3:.1f} ms, {where}")
    ages = getattr(getattr(result.source, "observe", None), "ages_s", None)  # a real arm's cameras (camera_setup)
    if ages:
        lines.insert(lines.index(f"servo loop: {r.timing.describe()}") + 1 + bool(queries),
                     f"policy's camera frames: {len(ages)} observations, age p50 {np.median(ages) * 1e3:.0f} ms, "
                     f"max {max(ages) * 1e3:.0f} ms (capture to observation, the older camera)")
    if result.execution is not None:
        lines.append(f"execution: {result.execution.describe()}")
    if result.camera_frames:
        fps = result.camera_frames / max(result.camera_render_s, 1e-9)
        lines.append(f"cameras: {result.camera_frames} frames rendered ({fps:.0f} frames/s while rendering)")
    if result.log is not None:
        problem = f"; LOG ERROR: {result.log.error}" if result.log.error else ""
        lines.append(f"log: {result.log.path} ({result.log.total} messages, {result.log.dropped} dropped{problem})")
    return "\n".join(lines)


def _stop_note(supervisor: SafetySupervisor) -> str:
    """For the first line (all `--quiet` prints): a run the supervisor stopped exits 1 even when the script ran out,
    so that line must say why."""
    if supervisor.state.moving_allowed:
        return ""
    stops = [e for e in supervisor.events if e.to_state == supervisor.state.value and e.from_state != e.to_state]
    return f"; the supervisor stopped the arm: {stops[-1].describe() if stops else supervisor.state.value}"


def _safety_summary(supervisor: SafetySupervisor, shown: int = 10) -> str:
    """The final state, then every state transition with its reason (interventions without one are counted)."""
    events = supervisor.events
    transitions = [e for e in events if e.from_state != e.to_state or e.kind in ("reset", "estop")]
    others = len(events) - len(transitions)
    lines = [f"safety: {supervisor.state.value}, {len(transitions)} transitions, {others} other events"]
    lines += [f"  {e.describe()}" for e in transitions[:shown]]
    if len(transitions) > shown:
        lines.append(f"  ... {len(transitions) - shown} more in the log")
    if others:
        first = next(e for e in events if e not in transitions)
        lines.append(f"  first other event: {first.describe()}")
    return "\n".join(lines)
