"""One supervised episode, written once: every entry point that moves an arm runs its episode through here.

    driver.connect -> enable -> SafetySupervisor -> supervisor.start(first state) -> prepare (a lead-in move)
      -> recorder.watch_safety -> make_source(supervisor) -> ControlLoop(source, observers).run
      -> closers (the tap's last block, the feed's worker) -> driver.stop -> disable -> close
      -> recorder.close(outcome or error)

Why one place: the clean-up must run whatever happened, and must not hide why the episode stopped. The FIRST cause
is kept: if anything up to the loop's end raises (a driver fault, a crashing source, Ctrl-C before the loop),
clean-up still runs, its own errors are collected (`SupervisedRun.cleanup_errors`, and as notes on the cause) and the
cause is what propagates and what the recorder's outcome record says. If the loop ended normally but the arm is in
an e-stop (the controller's, or ours) the driver refuses `disable`, and after a protective stop a driver may fail
it too (CAN drives far behind on queued SYNCs answer its SDO late); that failure is a consequence, so the stop is
the cause raised (a SafetyStop naming the supervisor's first stop event), the failure a note on it. A clean-up error
after a clean episode is itself the cause.

Usage (a scripted motion on the twin, recorded)::

    from stack.episode import run_supervised

    recorder = Recorder(path, arm, info).start()        # optional; started by the caller, closed here once
    run = run_supervised(TwinDriver(twin), arm, TwinClock(twin), lambda supervisor: ScriptedMotion(arm, waypoints),
                         rate_hz=125.0, max_ticks=60 * 125, observers=(keeper,), recorder=recorder)
    run.report.finished, run.supervisor.state, run.log  # LoopReport, SafetySupervisor, RecordingStats

A source made of chunks needs the supervisor (the executed-action tap leaves out the ticks under a stop), so
`make_source(supervisor)` is called once the supervisor exists; it returns a TargetSource, or an `EpisodeSource`
with observers that see each tick first (the tap) and closers to call after the loop. `chunk_execution` builds that
chunk pipeline (feed -> ChunkExecutor -> ExecutedActionTap) the same way for runs, replays and demonstrations; the
tap's `on_step(record, action, valid)` is the one place an executed action is captured.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from drivers.base import Driver
from safety.events import SafetyState
from safety.supervisor import SafetyConfig, SafetySupervisor
from stack.core.errors import SafetyStop
from stack.core.ticks import Clock, TargetSource, TickObserver, TickRecord
from stack.description import ArmSpec
from stack.execution.config import ExecutionConfig
from stack.execution.executor import ChunkExecutor
from stack.execution.feeds import ChunkSource, InlineChunkFeed, ThreadedChunkFeed
from stack.execution.latency import DelayedChunkFeed, LatencyModel
from stack.execution.tap import ExecutedActionTap
from stack.loop import ControlLoop, LoopReport

__all__ = ["ChunkExecution", "EpisodeRecorder", "EpisodeSource", "SupervisedRun", "chunk_execution",
           "ctrl_c_stops", "run_supervised"]


class EpisodeRecorder(Protocol):
    """What the runner needs of a recorder (logs.recorder.Recorder), already started by the caller."""

    def watch_safety(self, safety: SafetySupervisor) -> None: ...

    def on_tick(self, record: TickRecord) -> None: ...

    def close(self, outcome: dict | None = None) -> object: ...


@dataclass(frozen=True)
class EpisodeSource:
    """The loop's target source with what belongs to it: observers that see every tick before the episode's own
    (the executed-action tap), and closers called after the loop whatever happened (the tap's last block, a feed's
    worker thread)."""

    source: TargetSource
    observers: tuple[TickObserver, ...] = ()
    closers: tuple[Callable[[], None], ...] = ()


@dataclass
class SupervisedRun:
    """What one supervised episode left: the loop's report (None if it never ended normally), the supervisor (None if
    it was never made), the first cause of a failure, the clean-up errors after it, and what the recorder's close
    returned (logs.recorder.RecordingStats)."""

    report: LoopReport | None = None
    supervisor: SafetySupervisor | None = None
    source: EpisodeSource | None = None
    error: BaseException | None = None
    cleanup_errors: list[BaseException] = field(default_factory=list)
    log: object = None

    def outcome_record(self) -> dict[str, object]:
        """The recorder's outcome record: the loop's end (finished, ticks, safety state) and/or the first cause."""
        out: dict[str, object] = {}
        if self.report is not None:
            out.update(finished=self.report.finished, ticks=self.report.ticks,
                       safety_state=self.supervisor.state.value)
        if self.error is not None:
            out["error"] = _describe(self.error)
        if self.cleanup_errors and self.cleanup_errors[0] is not self.error:
            out["cleanup_error"] = "; ".join(_describe(e) for e in self.cleanup_errors if e is not self.error)
        return out


def run_supervised(driver: Driver, arm: ArmSpec, clock: Clock,
                   make_source: Callable[[SafetySupervisor], TargetSource | EpisodeSource], *,
                   rate_hz: float, max_ticks: int, safety: SafetyConfig = SafetyConfig(),
                   observers: Sequence[TickObserver] = (), recorder: EpisodeRecorder | None = None,
                   close_recorder: bool = True, prepare: Callable[[Driver, SafetySupervisor], None] | None = None,
                   outcome: Callable[[SupervisedRun], dict] | None = None, rest_at_limit: bool = False,
                   ctrl_c: bool = False, raise_error: bool = True,
                   wrap_supervisor: Callable[[SafetySupervisor], SafetySupervisor] | None = None) -> SupervisedRun:
    """Run one episode through a fresh SafetySupervisor on `driver` (not yet connected); see the module docstring.

    Observers see every tick, the wind-down of a stop included, in this order: the source's (the tap), `observers`,
    then `recorder` (last, so it logs what the others derived from the tick). `prepare(driver, supervisor)` runs
    after the supervisor has started and before the recorder watches it (a lead-in move, not recorded).
    `outcome(run)`, called when the loop ended normally and before the recorder closes, adds fields to the outcome
    record (and may log the task's events). `close_recorder=False` leaves the recorder to its caller (sim.demos
    closes it with the task's outcome). `rest_at_limit`: stream a stop to rest when `max_ticks` cuts the episode.
    `ctrl_c`: the first Ctrl-C is a protective stop and a clean end, the second an e-stop (`ctrl_c_stops`).
    With `raise_error` (the default) the first cause is raised after the clean-up; else it is left in `run.error`.
    `wrap_supervisor(supervisor)`: what the loop calls in the supervisor's place, a proxy that forwards to it (a
    benchmark's timing of `command`); `run.supervisor` and every hook still get the supervisor itself.
    """
    run = SupervisedRun()
    try:
        driver.connect()
        try:
            driver.enable()
            run.supervisor = SafetySupervisor(arm, driver, 1.0 / rate_hz, safety)
            run.supervisor.start(driver.read_state())
            if prepare is not None:
                prepare(driver, run.supervisor)
            if recorder is not None:
                recorder.watch_safety(run.supervisor)
            made = make_source(run.supervisor)
            run.source = made if isinstance(made, EpisodeSource) else EpisodeSource(made)
            supervisor = run.supervisor if wrap_supervisor is None else wrap_supervisor(run.supervisor)
            loop = ControlLoop(driver, supervisor, run.source.source, clock, rate_hz,
                               (*run.source.observers, *observers, *((recorder,) if recorder is not None else ())),
                               rest_at_limit=rest_at_limit)
            with ctrl_c_stops(loop) if ctrl_c else contextlib.nullcontext():
                run.report = loop.run(max_ticks=max_ticks)
        except BaseException as err:  # noqa: BLE001 - the first cause: kept, raised after the clean-up
            run.error = err
        finally:
            for closer in run.source.closers if run.source is not None else ():
                _attempt(run, closer)
            if run.supervisor is not None:  # the driver was enabled
                _attempt(run, driver.stop)
                _attempt(run, driver.disable)
            _attempt(run, driver.close)
    except BaseException as err:  # noqa: BLE001 - connect failed: nothing else ran
        run.error = err
    if run.error is None and run.cleanup_errors:
        run.error = _cause_after_clean_loop(run)
    if recorder is not None and close_recorder:
        run.log = _close_recorder(run, recorder, outcome)
    if run.error is not None and raise_error:
        raise run.error
    return run


def _attempt(run: SupervisedRun, step: Callable[[], None]) -> None:
    try:
        step()
    except BaseException as err:  # noqa: BLE001 - clean-up continues; the first cause is decided afterwards
        run.cleanup_errors.append(err)
        if run.error is not None and err is not run.error:
            run.error.add_note(f"during clean-up ({getattr(step, '__name__', 'close')}): {_describe(err)}")


def _cause_after_clean_loop(run: SupervisedRun) -> BaseException:
    """The loop ended normally, a clean-up step failed. After a stop (an e-stopped arm refusing `disable`, or drives
    slow to answer after a protective stop) the stop is the cause and the clean-up's failure a note on it."""
    first = run.cleanup_errors[0]
    supervisor = run.supervisor
    stopped = supervisor.state in (SafetyState.ESTOP, SafetyState.PROTECTIVE_STOP)
    faulted = run.report is not None and (run.report.final_state.is_fault or stopped)
    if not faulted:
        return first
    stops = [e for e in supervisor.events if e.kind in ("estop", "protective_stop")]
    cause = SafetyStop(f"the arm was stopped: {stops[0].describe() if stops else supervisor.state.value}")
    cause.add_note(f"during clean-up: {_describe(first)}")
    cause.__context__ = first
    return cause


def _close_recorder(run: SupervisedRun, recorder: EpisodeRecorder,
                    outcome: Callable[[SupervisedRun], dict] | None) -> object:
    record = run.outcome_record()
    if outcome is not None and run.report is not None:
        try:
            record.update(outcome(run))
        except Exception as err:  # noqa: BLE001 - a failing hook still leaves a finished log, and no earlier cause
            if run.error is None:
                run.error = err
                record["error"] = _describe(err)
            else:
                run.error.add_note(f"while writing the outcome: {_describe(err)}")
    return recorder.close(record)


def _describe(err: BaseException) -> str:
    return f"{type(err).__name__}: {err}"


@contextlib.contextmanager
def ctrl_c_stops(loop: ControlLoop):
    """While running: the first Ctrl-C asks the loop for a protective stop and a clean end of the episode; a
    second one raises KeyboardInterrupt, which the loop turns into an e-stop."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    presses = 0

    def on_interrupt(signum, frame):
        nonlocal presses
        presses += 1
        if presses > 1:
            raise KeyboardInterrupt
        print("Ctrl-C: protective stop (press Ctrl-C again for an e-stop)", file=sys.stderr)
        loop.request_stop("Ctrl-C: protective stop")

    previous = signal.signal(signal.SIGINT, on_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@dataclass(frozen=True)
class ChunkExecution:
    """The chunk pipeline of one episode: feed (inline or on a worker) -> ChunkExecutor (the loop's source) -> tap."""

    executor: ChunkExecutor
    tap: ExecutedActionTap
    feed: InlineChunkFeed | ThreadedChunkFeed

    def episode_source(self, before: tuple[TickObserver, ...] = ()) -> EpisodeSource:
        """The executor as the loop's source, the tap observing first (after `before`: a task that must update before
        its state is sampled); after the loop the tap's last block is delivered and the feed closed."""
        return EpisodeSource(self.executor, (*before, self.tap), (self.tap.close, self.feed.close))


def chunk_execution(arm: ArmSpec, execution: ExecutionConfig, servo_rate_hz: float, chunks: ChunkSource,
                    supervisor: SafetySupervisor, *, threaded: bool = False,
                    on_step: Callable[[TickRecord, np.ndarray, bool], None] | None = None,
                    latency: LatencyModel | None = None) -> ChunkExecution:
    """Chunks -> executor, with the executed-action tap feeding each executed block back to `chunks`.

    `threaded`: the source runs on a worker thread (ThreadedChunkFeed, asked `execution.request_lead_steps` early),
    so a slow chunk makes the arm hold instead of missing ticks; else inline on the servo thread.
    `on_step(record, action, valid)`: every action step's executed action (the approved target sent), valid False
    under a safety stop (the recorder's and the demonstrations' capture). `latency` (inline only): each chunk is
    held back by a simulated inference delay (stack.execution.latency.DelayedChunkFeed)."""
    feed = ThreadedChunkFeed(chunks, execution.request_lead_steps) if threaded else InlineChunkFeed(chunks)
    if not threaded and latency is not None and latency.active:  # a simulated inference delay
        feed = DelayedChunkFeed(chunks, latency, servo_rate_hz)
    tap = ExecutedActionTap(execution.block, feed.feed_executed, stopped=lambda: not supervisor.state.moving_allowed,
                            on_step=on_step)
    return ChunkExecution(ChunkExecutor(arm, execution, servo_rate_hz, feed, tap), tap, feed)
