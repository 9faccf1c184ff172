"""`python -m stack.run --robot nova` against an emulated controller that goes wrong mid-episode: the first cause of the
stop is what the summary and the exit line say, and no fault ends with exit 0 (issue 13's four reports)."""

import threading

import pytest

from sim.nova_controller import ControllerConfig, NovaController
from stack.run import main


@pytest.fixture
def emulator():
    with NovaController(ControllerConfig(dashboard_port=0, feedback_port=0, enable_s=0.05)) as controller:
        yield controller


def _run(controller, tmp_path, *extra):
    # A loaded 2-core machine can stall the in-process emulator for 0.2 s; these tests are about other faults, so
    # the driver's and the supervisor's feedback watches get the slack tests/nova/conftest.py gives the emulator's
    # other tests.
    config = tmp_path / "nova.toml"
    config.write_text("[nova]\nfeedback_timeout_s = 0.5\n[safety.watchdog]\nfeedback_timeout_s = 0.5\n")
    return main(["--robot", "nova", "--host", "127.0.0.1", "--dashboard-port", str(controller.dashboard_port),
                 "--feedback-port", str(controller.feedback_port), "--no-log", "--config", str(config), *extra])


def _once_streaming(controller, hook, servoj: int = 100):
    """Apply `hook` once the stack has streamed `servoj` ServoJ (0.8 s of motion at 125 Hz), so the fault lands
    mid-episode however long the start-up took on a loaded machine."""
    def wait_then_apply():
        for _ in range(3000):
            if len(controller.servoj_log) >= servoj:
                hook()
                return
            threading.Event().wait(0.005)

    threading.Thread(target=wait_then_apply, daemon=True).start()


def _servoj_after(controller, hook_name):
    at = controller.hooks.applied_ns[hook_name]
    return sum(1 for t, ok in controller.servoj_log if t > at and ok)


def test_nan_feedback_mid_episode_is_a_protective_stop_and_exit_1(emulator, capsys, tmp_path):
    _once_streaming(emulator, emulator.hooks.feedback_nan)
    assert _run(emulator, tmp_path) == 1
    out = capsys.readouterr().out
    assert "safety: protective_stop" in out and "measured joint positions are not 6 finite numbers" in out
    assert "nan deg" not in out  # the summary says the error cannot be measured, not "nan"


def test_an_arm_that_stops_moving_while_running_is_stopped_and_exit_1(emulator, capsys, tmp_path):
    _once_streaming(emulator, emulator.hooks.seize_arm, servoj=160)
    assert _run(emulator, tmp_path) == 1
    out, err = capsys.readouterr()
    assert "safety: protective_stop" in out and "does not follow its command" in out, err
    assert "beyond the tracking bound 0.266 rad" in out


def test_estop_mid_episode_reports_the_estop_not_the_clean_up(emulator, capsys, tmp_path):
    _once_streaming(emulator, emulator.hooks.press_estop)
    assert _run(emulator, tmp_path) == 1
    err = capsys.readouterr().err
    assert "emergency stop" in err.lower() or "estop" in err.lower(), err
    assert "LifecycleError" not in err and "disable()" not in err, err
    # Nothing streamed once the e-stop had been reported (two periods for the packet and the tick in flight).
    pressed = emulator.hooks.applied_ns["press_estop"]
    assert not [t for t, _ in emulator.servoj_log if t > pressed + 3 * 8_000_000]
