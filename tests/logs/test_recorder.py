"""The recorder writes what really happened, tick by tick, in a file both our reader and the stock reader read."""

import json
import os
import sys
import threading
import time

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from mcap.reader import make_reader

from logs import schemas
from logs.encode import decode_jpeg
from logs.metadata import EpisodeInfo, software_versions
from logs.reader import LogReader
from logs.recorder import LogConfig, Recorder
from sim.twin import Twin
from stack.description import arm_spec
from stack.core.errors import ConfigError
from stack.kinematics.model import ArmModel
from stack.core.settings import from_dict


def _decoded(path, topic):
    reader = LogReader(path)
    return [(m, reader.decode(m)) for m in reader.messages([topic])]


def test_every_tick_is_recorded_as_it_happened(recorded):
    path, stats, records, _ = recorded
    assert stats.dropped == 0 and stats.error is None
    measured = _decoded(path, schemas.JOINT_STATES)
    approved = _decoded(path, schemas.APPROVED)
    servo = _decoded(path, schemas.SERVO)
    assert len(measured) == len(approved) == len(servo) == len(records) == 150
    for record, (m, js), (_, target), (_, tick) in zip(records, measured, approved, servo):
        assert [j.name for j in js.joints] == list(arm_spec("nova5").joint_names) + ["gripper"]
        np.testing.assert_array_equal([j.position for j in js.joints[:6]], record.state.q)
        np.testing.assert_array_equal([j.velocity for j in js.joints[:6]], record.state.dq)
        assert js.joints[6].position == record.state.gripper
        np.testing.assert_array_equal([j.position for j in target.joints[:6]], record.approved.q)
        assert target.joints[6].position == record.approved.gripper
        assert tick["tick"] == record.tick and tick["safety"] == "normal" and tick["mode"] == "enabled"
        stamp = js.timestamp.seconds * 1_000_000_000 + js.timestamp.nanos
        assert stamp == m.publish_time_ns == record.state.stamp_ns
    wall = np.array([m.log_time_ns for m, _ in measured])
    assert np.all(np.diff(wall) >= 0) and abs(wall[-1] - time.time_ns()) < 600e9  # wall-clock ns, in order


def test_frames_are_jpeg_of_what_the_cameras_saw(recorded):
    path, _, _, frames = recorded
    images = _decoded(path, schemas.camera_topic("head"))
    assert len(images) == len(frames) > 0
    for (stamp, sent), (message, image) in zip(frames, images):
        assert image.format == "jpeg" and image.frame_id == "head_camera_optical" and message.publish_time_ns == stamp
        back = decode_jpeg(image.data)
        assert back.shape == sent["head"].shape
        assert np.abs(back.astype(int) - sent["head"].astype(int)).mean() < 4.0  # JPEG quality 90


@pytest.mark.parametrize("camera", ["head", "wrist"])
def test_logged_calibration_and_optical_frame_put_each_pixel_on_what_it_shows(recorded, camera):
    """What Foxglove's 3D panel does with a log: a pixel's ray from the camera's optical-frame pose (/tf) through its
    calibration. Checked against MuJoCo at the logged joint state: the geom each ray hits (mj_ray) must be the geom
    MuJoCo's segmentation render shows at that pixel, over every pixel that shows the arm. A wrong frame convention
    or intrinsics fails it (with the image rows flipped, 0-16 % of the rays agree)."""
    path, _, _, _ = recorded
    arm = arm_spec("nova5")
    optical = arm.optical_frame(camera)
    (_, calibration), *_ = _decoded(path, schemas.calibration_topic(camera))
    assert calibration.frame_id == optical and calibration.distortion_model == "plumb_bob"
    _, tf = _decoded(path, schemas.TRANSFORMS)[3]
    pose = next(t for t in tf.transforms if t.child_frame_id == optical)
    stamp = pose.timestamp.seconds * 10**9 + pose.timestamp.nanos
    state = next(js for m, js in _decoded(path, schemas.JOINT_STATES) if m.publish_time_ns == stamp)
    twin = Twin(arm)
    twin.reset(np.array([j.position for j in state.joints[:6]]), state.joints[6].position)  # the logged state
    width, height = calibration.width, calibration.height
    with mujoco.Renderer(twin.model, height, width) as renderer:
        renderer.enable_segmentation_rendering()
        renderer.update_scene(twin.data, camera=camera)
        segment = renderer.render()[:, :, 0]  # geom id per pixel (-1: background)

    rotation = pin.Quaternion(pose.rotation.w, pose.rotation.x, pose.rotation.y, pose.rotation.z).matrix()
    origin = np.array([pose.translation.x, pose.translation.y, pose.translation.z])
    pixel_to_ray = rotation @ np.linalg.inv(np.array(calibration.K).reshape(3, 3))
    arm_root = twin.model.body("base_link").id
    visible_groups, hit = np.array([1, 1, 1, 0, 0, 0], dtype=np.uint8), np.zeros(1, dtype=np.int32)
    shown = agree = 0
    for row, column in zip(*np.nonzero(segment >= 0)):
        geom = segment[row, column]
        if twin.model.body_rootid[twin.model.geom_bodyid[geom]] != arm_root:
            continue  # table and floor: large enough to agree by chance
        ray = pixel_to_ray @ np.array([column + 0.5, row + 0.5, 1.0])
        mujoco.mj_ray(twin.model, twin.data, origin, ray / np.linalg.norm(ray), visible_groups, 1, -1, hit)
        shown, agree = shown + 1, agree + (hit[0] == geom)
    assert shown >= 50
    assert agree >= 0.95 * shown  # edge pixels may go either way


def test_metadata_says_what_ran_and_how_it_ended(recorded):
    path = recorded[0]
    reader = LogReader(path).scan()
    assert reader.complete and reader.problem == ""
    episode = reader.metadata["episode"]
    assert (episode["robot"], episode["arm"], episode["task"], episode["instruction"]) == \
        ("sim", "nova5", "sway", "sway the arm")
    assert float(episode["servo_rate_hz"]) == 125.0 and episode["cameras"] == "head,wrist"
    assert reader.metadata["outcome"]["finished"] == "False"  # cut by max_ticks, as the loop reported
    assert reader.metadata["outcome"]["dropped"] == "0"
    assert reader.metadata["versions"]["mujoco"] != "not installed"
    assert json.loads(reader.attachments["config.json"]) == {"test": True}


def test_versions_name_the_cpu_kernels_a_loaded_policy_runs_on(monkeypatch):
    import torch

    assert software_versions()["torch_cpu_kernels"] == torch.backends.cpu.get_cpu_capability()
    monkeypatch.delitem(sys.modules, "torch")  # a log of a run without a policy does not import torch to say so
    versions = software_versions()
    assert versions["torch_cpu_kernels"] == "torch not loaded" and "torch" not in sys.modules


def test_stock_mcap_reader_reads_the_same_messages(recorded):
    path = recorded[0]
    ours = [(m.topic, m.log_time_ns, m.data) for m in LogReader(path).messages()]
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        stock = [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages(log_time_order=False)]
        metadata = {m.name for m in reader.iter_metadata()}
    assert stock == ours
    assert summary.statistics.message_count == len(ours)
    assert metadata == {"episode", "versions", "outcome"}
    assert {s.name for s in summary.schemas.values()} >= {"foxglove.JointStates", "foxglove.CompressedImage",
                                                          "foxglove.FrameTransforms", "foxglove.Log"}


def test_link_transforms_are_the_kinematics_of_the_measured_state(recorded):
    path, _, records, _ = recorded
    model = ArmModel(arm_spec("nova5"))
    by_stamp = {r.state.stamp_ns: r for r in records}
    transforms = _decoded(path, schemas.TRANSFORMS)
    assert len(transforms) == pytest.approx(150 / 125 * 25, abs=1.5)  # 25 Hz
    for message, tf in transforms:
        record = by_stamp[message.publish_time_ns]
        tcp = next(t for t in tf.transforms if t.child_frame_id == "tcp")
        expected = model.transform(record.state.q, "tcp", record.state.gripper)
        np.testing.assert_allclose([tcp.translation.x, tcp.translation.y, tcp.translation.z], expected[:3, 3],
                                   atol=1e-12)
        assert tcp.parent_frame_id == "world"


@pytest.mark.parametrize("rate", [20.0, 25.0, 7.5])
def test_executed_action_per_step_is_the_approved_target_of_its_first_tick(tmp_path, rate, record):
    stats, records, _ = record(tmp_path / "e.mcap", ticks=100, config=LogConfig(action_rate_hz=rate))
    executed = [d for _, d in _decoded(tmp_path / "e.mcap", schemas.EXECUTED)]
    steps = {}
    for r in records:  # an independent grouping of ticks into action steps
        steps.setdefault(int(np.floor(r.t * rate + 1e-6)), []).append(r)
    assert [e["step"] for e in executed] == sorted(steps)
    for e in executed:
        ticks = steps[e["step"]]
        np.testing.assert_array_equal(e["action"], np.append(ticks[0].approved.q, ticks[0].approved.gripper))
        assert e["stamp_ns"] == ticks[0].state.stamp_ns and e["valid"]


def test_safety_events_and_stack_events_land_on_the_log_topic(tmp_path, record):
    arm = arm_spec("nova5")

    class Far:
        def next_target(self, state, tick, t):
            from stack.core.proposal import Proposal
            return None if tick >= 30 else Proposal(np.append(arm.home + 0.5, 1.0))

    record(tmp_path / "e.mcap", ticks=30, source=Far())
    logs = [d for _, d in _decoded(tmp_path / "e.mcap", schemas.LOG)]
    assert [(entry.name, entry.level) for entry in logs] == [("safety", 2)]  # INFO: a clamp is not a fault
    assert "step beyond the velocity limit" in logs[0].message


def test_a_fault_mid_episode_leaves_a_readable_log_up_to_the_fault_and_through_the_stop(tmp_path, record):
    arm = arm_spec("nova5")

    class Crash:
        def next_target(self, state, tick, t):
            from stack.core.proposal import Proposal
            if tick == 40:
                raise RuntimeError("policy crashed")
            return Proposal(np.append(arm.home + 0.004 * tick, 1.0))  # moving when it crashes

    with pytest.raises(RuntimeError, match="policy crashed"):
        record(tmp_path / "e.mcap", ticks=100, source=Crash())
    reader = LogReader(tmp_path / "e.mcap")
    servo = [reader.decode(m) for m in reader.messages([schemas.SERVO])]
    logs = [reader.decode(m) for m in reader.messages([schemas.LOG])]
    ticks = [s["tick"] for s in servo]
    assert ticks[:40] == list(range(40)) and ticks == list(range(len(ticks))), ticks
    assert {s["safety"] for s in servo[:40]} == {"normal"}
    assert all(s["safety"] != "normal" for s in servo[40:])  # the controlled stop the loop streamed, logged
    assert any("policy crashed" in entry.message and entry.level == 4 for entry in logs)  # ERROR
    assert reader.complete, reader.problem
    assert reader.metadata["outcome"]["error"] == "aborted"


def test_a_stalled_writer_never_blocks_the_servo_thread_and_drops_are_counted(tmp_path):
    """A FIFO nobody reads: the writer really blocks in write(); enqueueing must carry on and count drops."""
    fifo = tmp_path / "stalled.mcap"
    os.mkfifo(fifo)
    read_end = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)
    try:
        arm = arm_spec("nova5")
        recorder = Recorder(fifo, arm, EpisodeInfo("sim", "nova5", 125.0), LogConfig(queue_size=64)).start()
        big = {"head": (np.random.default_rng(0).random((480, 640, 3)) * 255).astype(np.uint8)}  # ~0.5 MB JPEG
        for i in range(4):
            recorder.on_frames(i, big)
        time.sleep(1.0)  # the writer encodes them, flushes, fills the 64 KiB pipe and blocks in write()
        calls = 400
        start = time.perf_counter()
        for i in range(calls):
            recorder.on_frames(i, big)
            recorder.log_event(i, "info", f"event {i}")
        elapsed = time.perf_counter() - start
        assert recorder.stats.dropped >= 2 * calls - 64  # the writer was stuck: at most a queue's worth got in
        drained = []
        reader = threading.Thread(target=lambda: _drain(read_end, drained), daemon=True)
        reader.start()
        stats = recorder.close()
        reader.join(timeout=30)
        assert stats.error is None
        images = stats.messages[schemas.camera_topic("head")]
        assert stats.messages[schemas.calibration_topic("head")] == images  # one calibration beside each image
        assert images + stats.messages[schemas.LOG] + stats.dropped == 4 + 2 * calls  # every item written or counted
        assert elapsed < 5.0  # 800 enqueues against a stuck writer: one blocking call would hang here instead
    finally:
        os.close(read_end)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="per-thread scheduling is Linux's")
@pytest.mark.parametrize("priority", ["low", "normal"])
def test_the_writer_thread_alone_yields_the_cpu_to_the_servo_thread(tmp_path, priority):
    me = threading.get_native_id()
    own_policy, own_nice = os.sched_getscheduler(me), os.getpriority(os.PRIO_PROCESS, me)
    recorder = Recorder(tmp_path / "p.mcap", arm_spec("nova5"), EpisodeInfo("sim", "nova5", 125.0),
                        LogConfig(writer_priority=priority)).start()
    try:
        writer = recorder._thread.native_id
        expected = {"low": (own_policy, min(19, own_nice + 10)), "normal": (own_policy, own_nice)}[priority]
        deadline = time.monotonic() + 5.0
        seen = lambda: (os.sched_getscheduler(writer), os.getpriority(os.PRIO_PROCESS, writer))  # noqa: E731
        while seen() != expected and time.monotonic() < deadline:
            time.sleep(0.01)  # the writer sets its own priority as it starts
        assert seen() == expected
        assert (os.sched_getscheduler(me), os.getpriority(os.PRIO_PROCESS, me)) == (own_policy, own_nice)
        for i in range(50):
            recorder.log_event(i, "info", f"event {i}")
    finally:
        stats = recorder.close()
    assert stats.dropped == 0 and stats.messages.get(schemas.LOG) == 50  # a reniced writer still writes


def _drain(fd, out):
    import select

    while True:
        ready, _, _ = select.select([fd], [], [], 2.0)
        if not ready:
            return
        try:
            data = os.read(fd, 1 << 20)
        except BlockingIOError:
            continue
        if not data:
            return
        out.append(data)


def test_bad_log_level_and_bad_config_name_the_field(tmp_path):
    recorder = Recorder(tmp_path / "x.mcap", arm_spec("nova5"), EpisodeInfo("sim", "nova5", 125.0))
    with pytest.raises(ValueError, match="'loud' is not one of"):
        recorder.log_event(0, "loud", "hello")
    with pytest.raises(ConfigError, match="log.flush_period_s"):
        from_dict(LogConfig, {"flush_period_s": 5.0})
    with pytest.raises(ConfigError, match="log.queue_size"):
        LogConfig(queue_size=1)
    for priority in ("realtime", "idle"):  # idle: starved holding the interpreter lock under load (docs/logs.md)
        with pytest.raises(ConfigError, match="log.writer_priority"):
            from_dict(LogConfig, {"writer_priority": priority}, prefix="log")
