"""The supervised-episode runner (stack.episode): the first cause of a stop is the one raised and logged, the clean-up
runs whatever happened, observers see the wind-down, the recorder is closed exactly once.

Real twin, real faults (sim.faults injects them around the real twin driver), real recorder and reader.
"""

import numpy as np
import pytest

from logs.metadata import EpisodeInfo
from logs.reader import LogReader
from logs.recorder import LogConfig, Recorder
from safety.events import SafetyState
from sim.clock import TwinClock
from sim.faults import Fault, FaultyTwinDriver
from sim.twin import Twin
from sim.twin_driver import TwinDriver
from stack.core.errors import DriverFault, SafetyStop
from stack.core.proposal import Proposal
from stack.description import arm_spec
from stack.episode import EpisodeSource, run_supervised

ARM = arm_spec("nova5")
RATE = 125.0


class Sway:
    """Every joint sways around home for `ticks` ticks; `crash_at` raises there (a crashing policy)."""

    def __init__(self, ticks: int, crash_at: int | None = None):
        self.ticks, self.crash_at = ticks, crash_at

    def next_target(self, state, tick, t):
        if tick == self.crash_at:
            raise RuntimeError("the source crashed")
        if tick >= self.ticks:
            return None
        q = ARM.home + 0.3 * np.sin(2 * np.pi * 0.5 * t) * np.linspace(1.0, 0.5, 6)
        return Proposal(np.append(q, 0.5))


class Keeper:
    def __init__(self):
        self.records = []

    def on_tick(self, record):
        self.records.append(record)


class CountingRecorder(Recorder):
    """The real recorder, counting its close calls."""

    closes = 0

    def close(self, outcome=None):
        self.closes += 1
        return super().close(outcome)


def _recorder(tmp_path):
    info = EpisodeInfo("sim", ARM.name, RATE, task="sway")
    return CountingRecorder(tmp_path / "episode.mcap", ARM, info, LogConfig(transforms_rate_hz=0.0)).start()


def _outcome(tmp_path):
    reader = LogReader(tmp_path / "episode.mcap")
    for _ in reader.messages():  # the outcome is written last: read the whole file
        pass
    return reader.metadata["outcome"]


def _driver(faults=()):
    twin = Twin(ARM)
    return FaultyTwinDriver(TwinDriver(twin), faults), TwinClock(twin)


def test_a_clean_episode_ends_disabled_closed_and_logged(tmp_path):
    driver, clock = _driver()
    recorder, keeper = _recorder(tmp_path), Keeper()
    run = run_supervised(driver, ARM, clock, lambda supervisor: Sway(100), rate_hz=RATE, max_ticks=500,
                         observers=(keeper,), recorder=recorder, outcome=lambda run: {"task": "sway"})
    assert run.report.finished and run.report.ticks == 100 and run.error is None and run.cleanup_errors == []
    assert run.supervisor.state is SafetyState.NORMAL and len(keeper.records) == 100
    assert driver.inner.lifecycle.stage.value == "closed"
    assert recorder.closes == 1 and run.log.dropped == 0
    outcome = _outcome(tmp_path)
    assert (outcome["finished"], outcome["ticks"], outcome["safety_state"], outcome["task"]) == \
        ("True", "100", "normal", "sway")
    assert "error" not in outcome


def test_a_driver_fault_mid_episode_is_the_error_raised_not_the_clean_up_s(tmp_path):
    driver, clock = _driver((Fault("disconnect", 0.4),))
    recorder = _recorder(tmp_path)
    with pytest.raises(DriverFault, match="connection to the nova5 controller lost") as caught:
        run_supervised(driver, ARM, clock, lambda supervisor: Sway(500), rate_hz=RATE, max_ticks=500,
                       recorder=recorder)
    # stop() and disable() failed too (the link is gone): noted on the cause, never in its place
    assert any("during clean-up (stop)" in note for note in caught.value.__notes__)
    assert recorder.closes == 1
    assert _outcome(tmp_path)["error"].startswith("DriverFault: read_state: connection to the nova5 controller lost")


def test_without_raising_the_run_holds_the_cause_and_the_clean_up_errors(tmp_path):
    driver, clock = _driver((Fault("disconnect", 0.4),))
    run = run_supervised(driver, ARM, clock, lambda supervisor: Sway(500), rate_hz=RATE, max_ticks=500,
                         raise_error=False)
    assert isinstance(run.error, DriverFault) and run.report is None
    assert [type(e).__name__ for e in run.cleanup_errors] == ["DriverFault", "DriverFault"]  # stop, disable
    assert run.supervisor.state is not SafetyState.NORMAL


def test_a_controller_estop_is_the_cause_not_the_disable_it_makes_fail(tmp_path):
    """The loop ends normally (the supervisor held the arm); disable() then refuses an e-stopped driver."""
    driver, clock = _driver((Fault("estop", 0.4),))
    recorder = _recorder(tmp_path)
    with pytest.raises(SafetyStop, match="driver reports estop") as caught:
        run_supervised(driver, ARM, clock, lambda supervisor: Sway(200), rate_hz=RATE, max_ticks=500,
                       recorder=recorder)
    assert isinstance(caught.value.__context__, Exception)
    assert type(caught.value.__context__).__name__ == "LifecycleError"
    assert recorder.closes == 1
    outcome = _outcome(tmp_path)
    assert outcome["safety_state"] == "estop" and outcome["error"].startswith("SafetyStop: the arm was stopped")


class DisableTimesOut(FaultyTwinDriver):
    """The CAN case: drives far behind on queued SYNCs answer the disable's SDO too late."""

    def disable(self) -> None:
        raise DriverFault("disable: SDO timeout after 0.3 s (node 3)")


def test_a_protective_stop_is_the_cause_not_the_disable_that_timed_out_after_it(tmp_path):
    twin = Twin(ARM)
    driver = DisableTimesOut(TwinDriver(twin), (Fault("stall", 0.4),))  # the feedback watchdog stops the arm
    recorder = _recorder(tmp_path)
    with pytest.raises(SafetyStop, match="the arm was stopped: .*no fresh robot state") as caught:
        run_supervised(driver, ARM, TwinClock(twin), lambda supervisor: Sway(200), rate_hz=RATE, max_ticks=300,
                       recorder=recorder)
    assert any("SDO timeout" in note for note in caught.value.__notes__)  # the clean-up's failure: noted, not lost
    outcome = _outcome(tmp_path)
    assert outcome["safety_state"] == "protective_stop"
    assert outcome["error"].startswith("SafetyStop: the arm was stopped")


def test_a_crashing_source_is_raised_after_the_observers_saw_the_wind_down(tmp_path):
    driver, clock = _driver()
    recorder, keeper = _recorder(tmp_path), Keeper()
    closed = []
    source = EpisodeSource(Sway(500, crash_at=60), observers=(keeper,), closers=(lambda: closed.append(True),))
    with pytest.raises(RuntimeError, match="the source crashed"):
        run_supervised(driver, ARM, clock, lambda supervisor: source, rate_hz=RATE, max_ticks=500,
                       recorder=recorder)
    wind_down = [r for r in keeper.records if r.tick >= 60]
    assert wind_down and all(r.proposal.stale for r in wind_down)  # the controlled stop, streamed and observed
    last, before = wind_down[-1].approved.q, wind_down[-2].approved.q
    assert np.abs(last - before).max() < 1e-6 < np.abs(wind_down[0].approved.q - last).max()  # ... to rest
    assert closed == [True] and recorder.closes == 1
    assert driver.inner.lifecycle.stage.value == "closed"
    assert _outcome(tmp_path)["error"] == "RuntimeError: the source crashed"


def test_a_failure_before_the_loop_still_closes_the_driver_and_the_log(tmp_path):
    driver, clock = _driver()
    recorder = _recorder(tmp_path)

    def refuse(supervisor):
        raise ValueError("no source")

    with pytest.raises(ValueError, match="no source"):
        run_supervised(driver, ARM, clock, refuse, rate_hz=RATE, max_ticks=10, recorder=recorder)
    assert driver.inner.lifecycle.stage.value == "closed" and recorder.closes == 1
    assert _outcome(tmp_path)["error"] == "ValueError: no source"


def test_a_failing_outcome_hook_is_raised_and_the_log_still_finished(tmp_path):
    driver, clock = _driver()
    recorder = _recorder(tmp_path)

    def broken(run):
        raise KeyError("score")

    with pytest.raises(KeyError):
        run_supervised(driver, ARM, clock, lambda supervisor: Sway(20), rate_hz=RATE, max_ticks=50,
                       recorder=recorder, outcome=broken)
    outcome = _outcome(tmp_path)
    assert recorder.closes == 1 and outcome["finished"] == "True" and outcome["error"] == "KeyError: 'score'"


class CountingProxy:
    """Stands in for the supervisor in the loop, counting the calls it forwards (a benchmark's timing proxy)."""

    def __init__(self, inner):
        self.inner, self.calls = inner, {"command": 0, "continue_stop": 0}

    def __getattr__(self, name):
        attr = getattr(self.inner, name)
        if name not in self.calls:
            return attr

        def counted(*args):
            self.calls[name] += 1
            return attr(*args)

        return counted


def test_a_wrapped_supervisor_is_what_the_loop_calls_and_the_run_keeps_the_real_one():
    driver, clock = _driver()
    proxies, given = [], []

    def wrap(supervisor):
        proxies.append(CountingProxy(supervisor))
        return proxies[0]

    def make_source(supervisor):
        given.append(supervisor)
        return Sway(500, crash_at=40)

    run = run_supervised(driver, ARM, clock, make_source, rate_hz=RATE, max_ticks=500, raise_error=False,
                         wrap_supervisor=wrap)
    assert isinstance(run.error, RuntimeError) and given == [run.supervisor] and proxies[0].inner is run.supervisor
    assert proxies[0].calls["command"] == 40 and proxies[0].calls["continue_stop"] > 0  # the wind-down went through
    assert run.supervisor.state is not SafetyState.NORMAL and driver.inner.lifecycle.stage.value == "closed"
