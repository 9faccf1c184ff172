"""The DOBOT V4 codec: command text, replies (split or coalesced over reads), ErrorIDs, units."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivers.dobot import error_ids
from drivers.dobot.commands import (CommandFramer, format_command, format_number, joints_from_deg, joints_to_deg,
                                    parse_command, pose_from_mm_deg, pose_to_mm_deg, servo_j)
from drivers.dobot.replies import ReplyFramer, format_reply, parse_reply
from stack.core.errors import DriverFault, EStopEngaged, ProtocolError

angles = st.floats(-360, 360, allow_nan=False)


@given(st.lists(angles, min_size=6, max_size=6), st.floats(0.004, 3600), st.floats(20, 100), st.floats(200, 1000))
def test_servoj_text_parses_back_to_the_same_numbers(q, t, aheadtime, gain):
    text = servo_j(np.array(q), t, aheadtime, gain)
    assert "e" not in text.lower().replace("servoj", "").replace("aheadtime", "").replace("gain", "")
    cmd = parse_command(text)
    assert cmd.key == "servoj"
    np.testing.assert_allclose([float(a) for a in cmd.args], q, atol=1e-6)
    options = dict(cmd.options)
    assert options.keys() == {"t", "aheadtime", "gain"}
    assert float(options["t"]) == pytest.approx(t, abs=1e-6)


@given(st.floats(-1e6, 1e6, allow_nan=False))
def test_numbers_are_plain_decimals_within_a_micro_unit(x):
    text = format_number(x)
    assert set(text) <= set("-.0123456789")
    assert float(text) == pytest.approx(x, abs=5e-7)


def test_non_finite_numbers_are_refused_before_they_reach_the_controller():
    with pytest.raises(ValueError, match="non-finite"):
        format_number(float("nan"))


def test_lists_and_options_format_as_the_protocol_writes_them():
    assert format_command("MovJ", joint=[0, 10.5, -90, 0, 90, 0], v=50) == "MovJ(joint={0,10.5,-90,0,90,0},v=50)"
    assert format_command("EnableRobot") == "EnableRobot()"
    cmd = parse_command("movj( joint={1,2,3,4,5,6} , V=50 )")
    assert cmd.key == "movj" and cmd.options == (("joint", "{1,2,3,4,5,6}"), ("v", "50"))


@pytest.mark.parametrize("text", ["", "RobotMode", "(1)", "1Mode()", "Robot Mode()"])
def test_text_not_shaped_like_a_command_is_not_parsed(text):
    assert parse_command(text) is None


replies = st.sampled_from([
    "0,{},EnableRobot();", "0,{17},ServoJ(1,2,3,4,5,6,t=0.008);", "-2,{},ServoJ(0,0,0,0,0,0);",
    "0,{[[],[],[],[],[],[],[]]},GetErrorID();", "0,{1.5,2,3,4,5,6},GetAngle();", "-10000,{},Foo(1);",
])


@given(st.lists(replies, min_size=1, max_size=6), st.data())
def test_replies_split_or_coalesced_over_reads_frame_identically(texts, data):
    stream = "".join(texts).encode()
    cuts = sorted(data.draw(st.sets(st.integers(1, len(stream) - 1), max_size=12)))
    framer, got = ReplyFramer(), []
    for start, end in zip([0, *cuts], [*cuts, len(stream)]):
        got += framer.feed(stream[start:end])
    assert got == texts
    assert [parse_reply(t).echo for t in got] == [t.split("},", 1)[1].rstrip(";") for t in texts]


def test_reply_fields_and_values():
    reply = parse_reply("0,{[[22],[],[],[],[],[],[]]},GetErrorID();")
    assert (reply.error_id, reply.values, reply.name) == (0, "[[22],[],[],[],[],[],[]]", "GetErrorID")
    assert parse_reply("0,{1,-2.5},GetAngle();").numbers() == [1.0, -2.5]
    assert format_reply(-2, "", "ServoJ(1)") == "-2,{},ServoJ(1);"
    assert parse_reply(format_reply(0, [3.25, 4], "X()")).numbers() == [3.25, 4.0]


@pytest.mark.parametrize("text", ["OK;", "0;", "0,1,RobotMode();", "0,{1,RobotMode();"])
def test_malformed_replies_say_what_was_expected(text):
    with pytest.raises(DriverFault, match="malformed dashboard reply"):
        parse_reply(text)


def test_control_mode_not_tcp_is_explained():
    with pytest.raises(DriverFault, match="not in TCP/IP control mode"):
        parse_reply("Control Mode Is Not Tcp;")


@pytest.mark.parametrize("error_id, meaning", [
    (-1, "execution failed"), (-2, "robot in error state"), (-3, "e-stop pressed"), (-4, "powered off"),
    (-5, "script running"), (-6, "MoveJog axis does not match coordinate type"), (-7, "script paused"),
    (-8, "licence expired"), (-10000, "unknown command"), (-20000, "wrong number of parameters"),
    (-30001, "type error, required parameter 1"), (-40003, "range error, required parameter 3"),
    (-50002, "type error, optional parameter 2"), (-60001, "range error, optional parameter 1"),
    (-99, "undocumented ErrorID -99"),
])
def test_every_error_id_raises_with_its_documented_meaning(error_id, meaning):
    with pytest.raises(ProtocolError) as caught:
        error_ids.raise_for(error_id, "Cmd(1)")
    assert (caught.value.error_id, caught.value.meaning, caught.value.command) == (error_id, meaning, "Cmd(1)")
    assert meaning in str(caught.value) and "Cmd(1)" in str(caught.value)
    assert isinstance(caught.value, DriverFault)
    assert isinstance(caught.value, EStopEngaged) == (error_id == -3)  # only -3 says the arm's e-stop is down


def test_error_id_zero_is_accepted():
    error_ids.raise_for(0, "EnableRobot()")


@given(st.integers(1, 9999), st.sampled_from(sorted(error_ids.PARAMETER_ERRORS)))
def test_parameter_error_ids_round_trip(n, base):
    assert error_ids.meaning(error_ids.parameter_error(base, n)).endswith(f" {n}")


@given(st.lists(st.floats(-10, 10), min_size=6, max_size=6))
def test_unit_conversions_are_inverse_and_scaled(values):
    q = np.array(values)
    np.testing.assert_allclose(joints_from_deg(joints_to_deg(q)), q, atol=1e-12)
    np.testing.assert_allclose(joints_to_deg(q), q * 180 / np.pi)
    pose = pose_to_mm_deg(q)
    np.testing.assert_allclose(pose[:3], q[:3] * 1000)
    np.testing.assert_allclose(pose_from_mm_deg(pose), q, atol=1e-12)


def test_command_framer_splits_the_dashboard_stream_at_each_command():
    framer = CommandFramer()
    assert framer.feed(b"RobotMode()EnableRo") == ["RobotMode()"]
    assert framer.feed(b"bot(1.5)\nMovJ(joint={1,2,3,4,5,6})") == ["EnableRobot(1.5)", "MovJ(joint={1,2,3,4,5,6})"]
    assert framer.feed(b"hello\n") == ["hello"]  # answered "unknown command", not waited on forever
