"""NovaDriver against the emulated controller over real loopback sockets: lifecycle, freshness, faults on the
controller (e-stop, collision, stalled feedback, dropped dashboard) and what the stack does about them."""

import os
import threading
import time

import numpy as np
import pytest

from drivers.base import Driver
from stack.core.state import RobotMode
from drivers.dobot import FeedbackClock, NovaDriver
from safety.config import SafetyConfig, WatchdogConfig
from safety.supervisor import SafetySupervisor
from sim.nova_controller import ControllerConfig, NovaController
from stack.description import arm_spec
from stack.core.errors import ConfigError, DriverFault, EStopEngaged, LifecycleError, ProtocolError, SafetyStop
from stack.loop import ControlLoop
from stack.execution.motion import ScriptedMotion, Waypoint
from stack.core.proposal import Proposal

PERIOD = 0.008
RELAXED = SafetyConfig(watchdog=WatchdogConfig(feedback_timeout_s=0.5))  # a loaded test machine (see conftest)


def episode(driver, arm, offset=0.3, pause_s=0.0):
    """Supervisor + loop paced by the feedback, moving joint 1 by `offset` rad and back."""
    supervisor = SafetySupervisor(arm, driver, PERIOD, RELAXED)
    supervisor.start(driver.read_state())
    out = arm.home + np.array([offset, 0, 0, 0, 0, 0])
    source = ScriptedMotion(arm, [Waypoint(tuple(out), pause_s=pause_s), Waypoint(tuple(arm.home))])
    return supervisor, ControlLoop(driver, supervisor, source, FeedbackClock(driver.feedback, PERIOD), 125.0)


def wait_until(condition, timeout_s=3.0):
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.005)
    return True


def test_nova_driver_is_a_driver(make_driver):
    assert isinstance(make_driver(), Driver)


def test_misuse_is_refused_with_the_fix(make_driver, controller):
    driver = make_driver()
    with pytest.raises(LifecycleError, match=r"read_state\(\) needs .*connect\(\) first"):
        driver.read_state()
    driver.connect()
    state = driver.read_state()
    assert state.mode is RobotMode.DISABLED
    supervisor = SafetySupervisor(controller.spec, driver, PERIOD)
    supervisor.start(state)
    with pytest.raises(LifecycleError, match=r"send\(\) needs the driver enabled.*enable\(\) first"):
        supervisor.command(Proposal(np.append(controller.spec.home, 1.0)), state, tick=1)
    driver.enable()
    with pytest.raises(SafetyStop, match="only supervisor-approved targets"):
        driver.send(np.append(controller.spec.home, 1.0))
    assert controller.commands_seen.get("servoj", 0) == 0  # nothing unapproved reached the controller


def test_state_is_fresh_feedback_in_si_units(make_driver, controller):
    with make_driver() as driver:
        first = driver.read_state()
        wait_until(lambda: driver.read_state().seq > first.seq)
        second = driver.read_state()
        assert second.seq > first.seq and second.stamp_ns > first.stamp_ns
        # the controller's RunTime, when it measured: one 8 ms cycle per packet, whenever the host got them
        assert second.device_ns - first.device_ns == (second.seq - first.seq) * round(PERIOD * 1e9)
        np.testing.assert_allclose(second.q, controller.joint_positions(), atol=1e-3)  # radians, like the twin
        assert second.mode is RobotMode.DISABLED and second.extra["robot_mode"] == 4
        driver.enable()  # returns only once feedback shows ENABLE
        assert driver.read_state().mode is RobotMode.ENABLED
        assert driver.read_state().extra["robot_mode"] == 5


def test_enable_powers_on_first_when_the_arm_is_off():
    with NovaController(ControllerConfig(dashboard_port=0, feedback_port=0, start_powered=False, power_on_s=0.3,
                                         enable_s=0.05)) as c:
        from drivers.dobot import NovaConfig

        config = NovaConfig(host="127.0.0.1", dashboard_port=c.dashboard_port, feedback_port=c.feedback_port)
        with NovaDriver(c.spec, config) as driver:
            assert driver.read_state().extra["robot_mode"] == 3
            driver.enable()
            assert driver.read_state().mode is RobotMode.ENABLED
            assert c.commands_seen["poweron"] == 1


def test_a_stalled_feedback_stream_is_never_reported_as_fresh(make_driver, controller):
    with make_driver(feedback_timeout_s=0.1) as driver:
        driver.enable()
        assert wait_until(lambda: driver.read_state().seq > 2)
        controller.hooks.stall_feedback(0.5)
        time.sleep(0.03)
        seqs = {driver.read_state().seq for _ in range(3)}
        assert len(seqs) == 1  # inside the timeout: the same, not-fresh seq
        time.sleep(0.15)
        with pytest.raises(DriverFault, match=r"feedback stalled: no fresh packet .*nova\.feedback_timeout_s = 0\.1\)"):
            driver.read_state()
        assert driver.lifecycle.stage.value == "fault"
        time.sleep(0.4)
        driver.clear_fault()
        driver.enable()
        assert driver.read_state().mode is RobotMode.ENABLED


def test_a_feedback_stall_mid_episode_stops_the_arm(make_driver, controller):
    arm = controller.spec
    with make_driver(feedback_timeout_s=0.1) as driver:
        driver.enable()
        supervisor, loop = episode(driver, arm, offset=0.4)
        threading.Timer(0.4, controller.hooks.stall_feedback, args=(0.6,)).start()
        with pytest.raises(DriverFault, match="feedback stalled"):
            loop.run(max_ticks=1000)
        assert supervisor.state.value == "protective_stop"  # driver_failed: Stop() went to the controller
        assert controller.commands_seen.get("stop", 0) == 1
        time.sleep(0.3)
        assert np.abs(controller.joint_velocities()).max() < 0.01  # the controller holds the arm


def test_estop_pressed_on_the_controller_stops_the_stack_commanding(make_driver, controller):
    arm = controller.spec
    with make_driver(enable_timeout_s=0.3) as driver:
        driver.enable()
        supervisor, loop = episode(driver, arm, offset=0.25)
        threading.Timer(0.3, controller.hooks.press_estop).start()
        try:
            report = loop.run(max_ticks=1000)
            assert report.final_state.mode is RobotMode.ESTOP
        except ProtocolError as err:  # a ServoJ already on its way when the button went down
            assert err.error_id == -3
        assert supervisor.state.value == "estop"
        pressed_ns = controller.hooks.applied_ns["press_estop"]
        late = [t for t, _ in controller.servoj_log if t > pressed_ns + 2 * PERIOD * 1e9]
        assert late == []  # nothing was streamed once the e-stop had been reported
        assert any(t < pressed_ns for t, accepted in controller.servoj_log if accepted)
        state = driver.read_state()
        assert state.mode is RobotMode.ESTOP and "emergency stop" in state.message
        with pytest.raises(DriverFault, match="still faulted"):
            driver.clear_fault()  # the button is still down
        controller.hooks.release_estop()
        time.sleep(0.03)
        driver.clear_fault()
        driver.enable()
        assert driver.read_state().mode is RobotMode.ENABLED


def test_an_estop_refusal_before_the_feedback_shows_it_is_recorded_as_an_estop(make_driver, controller):
    # The race of the test above made deterministic: the refusal of a ServoJ (-3) reaches the stack first.
    arm = controller.spec
    with make_driver() as driver:
        driver.enable()
        supervisor = SafetySupervisor(arm, driver, PERIOD, RELAXED)
        state = driver.read_state()
        supervisor.start(state)
        controller.hooks.press_estop()
        assert wait_until(lambda: controller.state.estop_button)
        supervisor.command(Proposal(np.append(arm.home, 1.0)), state, tick=1)
        assert wait_until(lambda: driver.unsafe_dashboard("test: count replies").outstanding == 0, 1.0)
        with pytest.raises(ProtocolError) as caught:
            driver.read_state()
        assert caught.value.error_id == -3 and isinstance(caught.value, EStopEngaged)
        supervisor.driver_failed(2, caught.value)
        assert supervisor.state.value == "estop" and "e-stop is engaged" in supervisor.events[-1].reason
        assert controller.commands_seen.get("stop", 0) == 0  # nothing asked of a controller that has halted the arm


def test_dashboard_dropped_mid_episode_then_reconnect(make_driver, controller):
    arm = controller.spec
    with make_driver() as driver:
        driver.enable()
        supervisor, loop = episode(driver, arm, offset=0.4)
        threading.Timer(0.4, controller.hooks.drop_dashboard).start()
        with pytest.raises(DriverFault, match="dashboard|closed"):
            loop.run(max_ticks=1000)
        assert supervisor.state.value == "protective_stop"
        assert controller.dashboard.clients_served == 2  # driver.stop() reconnected to say Stop()
        assert controller.commands_seen.get("stop", 0) == 1
        time.sleep(0.3)
        assert np.abs(controller.joint_velocities()).max() < 0.01
        accepted = sum(ok for _, ok in controller.servoj_log)
        driver.clear_fault()
        driver.enable()
        supervisor, loop = episode(driver, arm, offset=0.1)
        report = loop.run(max_ticks=1000)
        assert report.finished
        # every tick's ServoJ accepted, none lost or doubled (the last may still be in flight when run() returns)
        wait_until(lambda: sum(ok for _, ok in controller.servoj_log) - accepted >= report.ticks, 1.0)
        assert sum(ok for _, ok in controller.servoj_log) - accepted == report.ticks


def test_collision_on_the_controller_is_reported_and_cleared(make_driver, controller):
    with make_driver() as driver:
        driver.enable()
        controller.hooks.inject_collision()
        assert wait_until(lambda: driver.read_state().mode is RobotMode.COLLISION)
        state = driver.read_state()
        assert state.collision and state.is_fault and "collision" in state.message
        driver.clear_fault()
        driver.enable()
        assert driver.read_state().mode is RobotMode.ENABLED and not driver.read_state().collision


def test_software_estop_and_its_release(make_driver, controller):
    with make_driver() as driver:
        driver.enable()
        driver.estop()
        assert wait_until(lambda: driver.read_state().mode is RobotMode.ESTOP)
        assert controller.state.estop_command
        driver.clear_fault()  # releases its own EmergencyStop(1), then ClearError
        driver.enable()
        assert driver.read_state().mode is RobotMode.ENABLED


def test_streaming_while_a_queue_motion_runs_is_refused_as_error_state(make_driver, controller):
    arm = controller.spec
    with make_driver() as driver:
        driver.enable()
        supervisor = SafetySupervisor(arm, driver, PERIOD)
        state = driver.read_state()
        supervisor.start(state)
        target = np.degrees(arm.home) + [20, 0, 0, 0, 0, 0]
        driver.unsafe_dashboard("test: a queue motion runs").request(
            "MovJ(joint={" + ",".join(f"{v:.3f}" for v in target) + "})")
        supervisor.command(Proposal(np.append(arm.home, 1.0)), state, tick=1)  # written; the servo does not wait
        # The refusal reaches the next tick's calls, as soon as its reply is in.
        assert wait_until(lambda: driver.unsafe_dashboard("test: count replies").outstanding == 0, 1.0)
        with pytest.raises(ProtocolError) as caught:
            driver.read_state()
        assert caught.value.error_id == -2 and caught.value.meaning == "robot in error state"
        assert "ServoJ" in caught.value.command and driver.lifecycle.stage.value == "fault"


def _open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def test_close_leaks_no_socket_and_frees_the_single_dashboard_slot(make_driver, controller):
    warm_up = make_driver()  # first use: imports, lazily opened files
    warm_up.connect()
    warm_up.close()

    def gone():
        return not controller.dashboard.has_client and controller.feedback.client_count == 0

    assert wait_until(gone, 1.0)  # the emulator (same process) notices a closed feedback client on its next send
    before = _open_fds()
    for _ in range(3):
        driver = make_driver()
        driver.connect()  # the controller takes one client: this works only if the last one really closed
        driver.enable()
        driver.close()
        assert wait_until(gone, 1.0)
        assert not driver.feedback.running
    assert _open_fds() == before
    assert controller.dashboard.clients_served == 4


def test_a_second_stack_cannot_take_an_occupied_dashboard(make_driver):
    first = make_driver()
    first.connect()
    second = make_driver(connect_timeout_s=0.3)
    with pytest.raises(DriverFault, match="one dashboard client at a time"):
        second.connect()
    assert first.read_state().mode is RobotMode.DISABLED  # the first is unaffected


def test_the_wrong_arm_is_named(controller, nova_config):
    driver = NovaDriver(arm_spec("nova2"), nova_config())
    with pytest.raises(ConfigError, match=r"arm: the controller reports CRRobotType 103, not nova2"):
        driver.connect()


def test_a_controller_not_in_tcp_mode_is_explained(make_driver, controller):
    controller.hooks.set_control_mode(tcp=False)
    time.sleep(0.03)
    with pytest.raises(DriverFault, match="not in TCP/IP control mode"):
        make_driver(connect_timeout_s=0.3).connect()


def test_no_controller_at_the_address_says_what_to_check():
    from drivers.dobot import NovaConfig

    driver = NovaDriver(arm_spec("nova5"), NovaConfig(host="127.0.0.1", dashboard_port=9, feedback_port=9,
                                                      connect_timeout_s=0.2))
    with pytest.raises(DriverFault, match="cannot reach the feedback port 127.0.0.1:9"):
        driver.connect()


def test_load_outside_the_arms_range_is_a_config_error(nova_config):
    with pytest.raises(ConfigError, match=r"nova.load_kg: 4.0 kg exceeds the nova2 payload range"):
        NovaDriver(arm_spec("nova2"), nova_config(load_kg=4.0))


def test_the_feedback_clock_ticks_on_fresh_packets_and_never_waits_forever(make_driver, controller):
    with make_driver() as driver:
        clock = FeedbackClock(driver.feedback, PERIOD)
        start = clock.now_ns()
        seqs, gave_up = [], []
        for k in range(1, 26):
            before = clock.waits_timed_out
            clock.sleep_until(start + k * round(PERIOD * 1e9))
            seqs.append(driver.read_state().seq)
            gave_up.append(clock.waits_timed_out > before)
        # each tick on a packet of its own (unless the packet was so late that the tick went ahead without it), and
        # most on time: on a quiet VM 0-2 of 25 gave up, 3 of 5 on CI at half speed (21 Dec), so the bound is loose
        assert all(b > a or late for a, b, late in zip(seqs, seqs[1:], gave_up[1:]))
        assert sum(gave_up) < len(gave_up) / 2, gave_up
        controller.hooks.stall_feedback(0.3)
        time.sleep(0.02)
        t = clock.now_ns()
        clock.sleep_until(t + round(PERIOD * 1e9))
        waited = (clock.now_ns() - t) / 1e9
        assert clock.waits_timed_out >= 1 and waited < 0.1  # gave up half a period after the tick's time
