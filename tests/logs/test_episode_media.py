"""What the main job writes beside its log: the head camera as an mp4 with the outcome in its last second
(logs/video.py), and a PNG of the joints with the safety events marked (logs.plot.plot_episode)."""

import av
import cv2
import numpy as np
import pytest

from logs.episode import load_episode
from logs.plot import _ERROR, _INFO, _WARNING, plot_episode
from logs.video import MIN_WIDTH, outcome_text, write_video

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _decode(path):
    with av.open(str(path)) as container:
        return [frame.to_ndarray(format="rgb24") for frame in container.decode(video=0)]


def _green_text(image):
    """Pixels of the success banner's green text."""
    r, g, b = (image[..., i].astype(int) for i in range(3))
    return int(np.sum((g > 150) & (r < 140) & (b < 140)))


def test_the_video_has_every_logged_head_frame_and_the_outcome_at_the_end(tmp_path, record):
    log = tmp_path / "episode.mcap"
    record(log, ticks=150, cameras=True, camera_every=12)  # 13 head frames, 10.4 Hz
    episode = load_episode(log)
    frames = _decode(write_video(episode, tmp_path / "episode.mp4"))
    assert len(frames) == len(episode.frames["head"]) == 13
    height, width = frames[0].shape[:2]
    assert width >= MIN_WIDTH and width % 2 == 0 and height % 2 == 0
    logged = [cv2.resize(episode.frames["head"].image(i), (width, height), interpolation=cv2.INTER_NEAREST)
              for i in (0, len(frames) - 1)]
    strip = slice(height - height // 8, height)
    assert np.abs(frames[0].astype(int) - logged[0]).mean() < 12  # the camera itself (lossy, so not exact)
    assert _green_text(frames[-1][strip]) > 50 and _green_text(frames[0][strip]) == 0  # "SUCCESS" at the end
    assert np.abs(frames[-1][strip].astype(int) - logged[1][strip]).mean() > 30  # the strip is darkened
    assert outcome_text(episode) == "SUCCESS"


def test_a_log_without_frames_is_named(tmp_path, record):
    log = tmp_path / "episode.mcap"
    record(log, ticks=20)
    with pytest.raises(Exception, match="--video: .* holds no head camera frames"):
        write_video(load_episode(log), tmp_path / "x.mp4")


def _event_at(tick, level):
    def hooks(recorder):
        class Event:
            def on_tick(self, record):
                if record.tick == tick:
                    recorder.log_event(record.state.stamp_ns, level, "test: a stop", source="safety")
        return [Event()]
    return hooks


def _has(image, bgr):
    return bool(np.any(np.all(image == np.array(bgr, np.uint8), axis=-1)))


@pytest.mark.parametrize("level, colour", [("warning", _WARNING), ("error", _ERROR)])
def test_the_plot_draws_the_joints_and_marks_each_safety_event(tmp_path, record, level, colour):
    quiet, eventful = tmp_path / "quiet.mcap", tmp_path / "eventful.mcap"
    record(quiet, ticks=100)
    record(eventful, ticks=100, hooks=_event_at(50, level))
    paths = [plot_episode(tmp_path / f"{p.stem}.png", load_episode(p)) for p in (quiet, eventful)]
    images = []
    for path in paths:
        assert path.read_bytes()[:8] == PNG_SIGNATURE
        images.append(cv2.imread(str(path)))
        assert images[-1] is not None and images[-1].shape[0] > 7 * 100  # one panel per joint and the gripper
    assert not _has(images[0], colour) and _has(images[1], colour)
    assert _has(images[0], _INFO) and _has(images[1], _INFO)  # both episodes start with a clamp (an info event)
    tall = np.all(images[1] == np.array(colour, np.uint8), axis=-1).sum(axis=0) > 300  # a line through the panels,
    columns = np.where(tall)[0]  # not the event list's text below them (its length varies with the events)
    middle = 70 + (1100 - 70 - 20) * 50 / 99  # tick 50 of 0..99 across the panels
    assert abs(np.median(columns) - middle) < 5  # the line stands at the event's time


def test_the_main_job_writes_its_plot_and_video(tmp_path, capsys):
    from stack.run import main

    video = tmp_path / "r3.mp4"
    assert main(["--robot", "sim", "--step-limit", "20", "--log-dir", str(tmp_path), "--video", str(video)]) == 0
    out = capsys.readouterr().out
    (log,) = tmp_path.glob("*_sim/episode.mcap")
    assert f"plot: {log.with_name('episode.png')}" in out and f"video: {video}" in out
    assert log.with_name("episode.png").read_bytes()[:8] == PNG_SIGNATURE
    assert len(_decode(video)) == len(load_episode(log).frames["head"]) > 0


@pytest.mark.parametrize("flags, problem", [
    (["--no-log"], "drop --no-log"), (["--no-cameras"], "needs the twin's cameras"), ([], "is not an .mp4 file"),
])
def test_a_video_that_cannot_be_made_is_refused_before_the_run(flags, problem, tmp_path, capsys):
    from stack.run import main

    name = "v.avi" if not flags else "v.mp4"
    assert main(["--robot", "sim", "--video", str(tmp_path / name), *flags]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --video:") and problem in err
