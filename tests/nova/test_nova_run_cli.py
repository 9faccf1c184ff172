"""`python -m stack.run --robot nova`: its flags, and the errors a user sees when the controller is not there."""

from stack.run import build_parser, config_from_args, main


def test_nova_flags_reach_the_config():
    args = build_parser().parse_args(["--robot", "nova", "--host", "127.0.0.1", "--dashboard-port", "1234",
                                      "--feedback-port", "5678"])
    config = config_from_args(args)
    assert config.robot == "nova"
    assert (config.nova.host, config.nova.dashboard_port, config.nova.feedback_port) == ("127.0.0.1", 1234, 5678)
    assert config_from_args(build_parser().parse_args([])).nova.dashboard_port == 29999  # the controller's default


def test_a_bad_port_names_the_field(capsys):
    assert main(["--robot", "nova", "--dashboard-port", "70000", "--no-log"]) == 2
    assert "nova.dashboard_port" in capsys.readouterr().err


def test_a_servo_rate_too_fast_for_servoj_names_the_field(capsys):
    assert main(["--robot", "nova", "--servo-rate", "500", "--no-log"]) == 2
    err = capsys.readouterr().err
    assert "loop.servo_rate_hz" in err and "0.004" in err


def test_no_controller_listening_says_what_to_check(capsys, tmp_path):
    code = main(["--robot", "nova", "--host", "127.0.0.1", "--dashboard-port", "9", "--feedback-port", "9",
                 "--no-log", "--config", str(_fast_timeouts(tmp_path))])
    assert code == 1
    assert "cannot reach the feedback port 127.0.0.1:9" in capsys.readouterr().err


def _fast_timeouts(tmp_path):
    path = tmp_path / "nova.toml"
    path.write_text("[nova]\nconnect_timeout_s = 0.2\n")
    return path
