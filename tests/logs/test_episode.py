"""Episodes read back from logs, resampled to the action rate, as training arrays policies/data.py loads."""

import shutil

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from logs.episode import derive_steps, hold_indices, load_episode
from logs.training import chunk_targets, training_arrays
from policies.data import Episode as PolicyEpisode
from policies.data import chunk_target


def test_ticks_read_back_equal_what_the_loop_did(recorded):
    path, _, records, _ = recorded
    episode = load_episode(path)
    assert episode.complete and len(episode.ticks) == len(records)
    np.testing.assert_array_equal(episode.ticks.q[:, :6], [r.state.q for r in records])
    np.testing.assert_array_equal(episode.ticks.q[:, 6], [r.state.gripper for r in records])
    np.testing.assert_array_equal(episode.ticks.approved[:, :6], [r.approved.q for r in records])
    np.testing.assert_array_equal(episode.ticks.proposed, [r.proposal.target for r in records])
    np.testing.assert_array_equal(episode.ticks.stamp_ns, [r.state.stamp_ns for r in records])
    assert set(episode.ticks.safety) == {"normal"}
    assert sorted(episode.frames) == ["head", "wrist"]
    assert (episode.task, episode.instruction, episode.servo_rate_hz) == ("sway", "sway the arm", 125.0)


def test_steps_derived_offline_equal_the_steps_recorded_online(recorded):
    episode = load_episode(recorded[0])
    offline = derive_steps(episode.ticks, episode.action_rate_hz)
    np.testing.assert_array_equal(offline.step, episode.steps.step)
    np.testing.assert_array_equal(offline.stamp_ns, episode.steps.stamp_ns)
    np.testing.assert_array_equal(offline.executed, episode.steps.executed)


@given(st.lists(st.integers(0, 10**6), min_size=1, max_size=30, unique=True),
       st.lists(st.integers(-10, 10**6 + 10), min_size=1, max_size=30))
def test_hold_picks_the_latest_sample_at_or_before_each_query(samples, queries):
    samples = np.sort(np.array(samples))
    queries = np.array(queries)
    picks = hold_indices(samples, queries)
    for q, i in zip(queries, picks):
        if q < samples[0]:
            assert i == 0
        else:
            assert samples[i] <= q and (i == len(samples) - 1 or samples[i + 1] > q)


@given(st.integers(1, 25), st.integers(1, 12))
def test_chunk_targets_match_the_policies_definition(length, horizon):
    executed = np.arange(length * 7, dtype=np.float32).reshape(length, 7)
    targets, mask = chunk_targets(executed, horizon)
    for t in range(length):
        expected, expected_mask = chunk_target(executed, t, horizon)
        np.testing.assert_array_equal(targets[t], expected)
        np.testing.assert_array_equal(mask[t], expected_mask)


def test_training_arrays_are_the_policies_format_at_the_action_rate(recorded):
    path, _, records, frames = recorded
    episode = load_episode(path)
    arrays = training_arrays(episode, horizon=8)
    policy_episode = PolicyEpisode(arrays["state"], arrays["executed"], str(arrays["instruction"]),
                                   {cam: arrays[f"images_{cam}"] for cam in ("head", "wrist")})
    steps = int(np.ceil(150 / 125 * 20))  # 1.2 s at 20 Hz
    assert policy_episode.length == steps == len(episode.steps)
    by_stamp = {r.state.stamp_ns: r for r in records}
    for k in range(steps):
        record = by_stamp[int(episode.steps.stamp_ns[k])]  # the observation is the step's first tick
        np.testing.assert_allclose(arrays["state"][k], np.append(record.state.q, record.state.gripper), atol=1e-6)
        shown = max(i for i, (stamp, _) in enumerate(frames) if stamp <= record.state.stamp_ns)
        diff = np.abs(arrays["images_head"][k].astype(int) - frames[shown][1]["head"].astype(int)).mean()
        assert diff < 4.0  # the frame shown at that time (JPEG tolerance)
    assert arrays["chunk_targets"].shape == (steps, 8, 7) and arrays["chunk_mask"][-1].sum() == 1


def test_object_poses_and_policy_chunks_come_along(tmp_path, record):
    class Feeder:
        def __init__(self, recorder):
            self.recorder = recorder

        def on_tick(self, r):
            self.recorder.record_objects(r.state.stamp_ns, [r.tick, 2.0 * r.tick, 0.5])
            if r.tick % 25 == 0:
                self.recorder.record_chunk(r.state.stamp_ns, np.full((4, 7), float(r.tick)), step=r.tick // 25)

    record(tmp_path / "e.mcap", ticks=100, hooks=lambda recorder: [Feeder(recorder)])
    episode = load_episode(tmp_path / "e.mcap")
    arrays = training_arrays(episode)
    first_ticks = episode.ticks.tick[hold_indices(episode.ticks.stamp_ns, episode.steps.stamp_ns)]
    np.testing.assert_array_equal(arrays["objects"][:, 0], first_ticks)
    np.testing.assert_array_equal(arrays["policy_chunk_steps"], [0, 1, 2, 3])
    np.testing.assert_array_equal(arrays["policy_chunks"][:, 0, 0], [0, 25, 50, 75])


@pytest.fixture(scope="module")
def many_chunks(tmp_path_factory, record):
    """A log flushed every 10 ms, so it holds many chunks a cut can fall between."""
    from logs.recorder import LogConfig

    path = tmp_path_factory.mktemp("many") / "e.mcap"
    record(path, ticks=300, cameras=True, config=LogConfig(flush_period_s=0.01))
    return path, load_episode(path)


@given(st.floats(0.02, 0.999))
def test_a_log_cut_anywhere_reads_back_as_a_prefix_of_the_whole(many_chunks, tmp_path_factory, fraction):
    path, whole = many_chunks
    data = path.read_bytes()
    cut = tmp_path_factory.mktemp("cut") / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * fraction)])
    part = load_episode(cut)
    assert not part.complete and part.problem
    n = len(part.ticks)
    np.testing.assert_array_equal(part.ticks.q, whole.ticks.q[:n])
    np.testing.assert_array_equal(part.ticks.approved, whole.ticks.approved[:n])
    np.testing.assert_array_equal(part.steps.executed, whole.steps.executed[: len(part.steps)])
    for cam, frames in part.frames.items():
        assert frames.jpeg == whole.frames[cam].jpeg[: len(frames)]
    if fraction > 0.9:
        assert n > len(whole.ticks) // 2  # small chunks: a late cut keeps most of the episode
    shutil.rmtree(cut.parent)
