"""Ctrl-C in `python -m stack.run`: the first is a protective stop and a clean end, the second an e-stop.

Real SIGINTs to this process, handled by stack.run's handler around a real loop on the twin.
"""

import os
import signal

import pytest

from safety.events import SafetyState
from stack.description import arm_spec
from stack.run import _safety_summary, ctrl_c_stops


class Interrupts:
    """Observer: sends this process a real SIGINT at the given ticks."""

    def __init__(self, *ticks):
        self.ticks = list(ticks)

    def on_tick(self, record):
        for _ in range(self.ticks.count(record.tick)):
            os.kill(os.getpid(), signal.SIGINT)


def test_the_first_ctrl_c_is_a_protective_stop_and_a_clean_end(make_rig, moves):
    rig = make_rig(arm_spec("nova5"))
    loop = rig.loop(moves([2.0, 0, 0, 0, 0, 0]), (Interrupts(30),))
    before = signal.getsignal(signal.SIGINT)
    with ctrl_c_stops(loop):
        report = loop.run(max_ticks=400)
    assert signal.getsignal(signal.SIGINT) is before  # the handler is only ours while the loop runs
    assert report.stopped_by == "Ctrl-C: protective stop" and not report.finished
    assert rig.supervisor.state is SafetyState.PROTECTIVE_STOP
    rig.settle()
    assert rig.at_rest() and rig.violations() == []
    summary = _safety_summary(rig.supervisor)
    assert "safety: protective_stop, 1 transitions" in summary
    assert "protective_stop (normal -> protective_stop): Ctrl-C: protective stop" in summary


@pytest.mark.parametrize("second", [30, 40])  # before the loop saw the first (same tick), and during the stop
def test_a_second_ctrl_c_is_an_estop(make_rig, moves, second):
    rig = make_rig(arm_spec("nova5"))
    loop = rig.loop(moves([2.0, 0, 0, 0, 0, 0]), (Interrupts(30, second),))
    with ctrl_c_stops(loop):
        report = loop.run(max_ticks=400)
    assert report.stopped_by.startswith("Ctrl-C")
    assert rig.supervisor.state is SafetyState.ESTOP and "second interrupt" in rig.supervisor.events[-1].reason
    assert rig.driver.read_state().mode.value == "estop"
    rig.settle()
    assert rig.at_rest() and rig.violations() == []
