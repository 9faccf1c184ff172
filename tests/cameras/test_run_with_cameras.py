"""`python -m stack.run --robot nova --camera NAME=SOURCE`: the emulator's streams recorded in the run's log, with
each frame's capture time; the option refused where it means nothing."""

from logs import schemas
from logs.reader import LogReader
from stack.run import main

from .conftest import LOOPBACK


def test_a_nova_run_records_the_real_cameras_streams(streaming_controller, tmp_path, capsys):
    controller, server = streaming_controller
    # 0.5 s before feedback counts as stalled (default 0.1): the in-process emulator renders and encodes the streams
    # beside the run on 2 shared cores (tests/nova/conftest.py does the same for the same reason)
    config = tmp_path / "nova.toml"
    config.write_text("[nova]\nfeedback_timeout_s = 0.5\nenable_timeout_s = 3.0\n"
                      "[safety.watchdog]\nfeedback_timeout_s = 0.5\n")  # the supervisor's own stale-state watch too
    code = main(["--robot", "nova", "--config", str(config), "--host", LOOPBACK,
                 "--dashboard-port", str(controller.dashboard_port),
                 "--feedback-port", str(controller.feedback_port), "--camera", f"head={server.url(LOOPBACK, 'head')}",
                 "--camera", f"wrist={server.url(LOOPBACK, 'wrist')}", "--log-dir", str(tmp_path), "--quiet"])
    assert code == 0, capsys.readouterr()
    log = next(tmp_path.glob("*_nova/episode.mcap"))
    reader = LogReader(log)
    for camera in ("head", "wrist"):
        messages = list(reader.messages([schemas.camera_topic(camera)]))
        assert len(messages) >= 40, camera  # 10 Hz recording of a 15 fps stream over the 6 s scripted move
        stamps = [m.publish_time_ns for m in messages]
        assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)  # each frame once, at its capture time
        calibration = reader.decode(next(iter(reader.messages([schemas.calibration_topic(camera)]))))
        assert (calibration.width, calibration.height) == (160, 120)


def test_camera_is_refused_on_the_twin_and_a_bad_source_named(capsys):
    assert main(["--robot", "sim", "--camera", "head=0", "--no-log"]) == 2
    assert "cameras.sources" in capsys.readouterr().err
    assert main(["--robot", "nova", "--camera", "head=webcam", "--no-log"]) == 2
    assert "camera.head.source" in capsys.readouterr().err
