"""Training at scale (issue 18): instructions of every catalogue task fit, several demonstration sets mix with
per-task weights and object slots, resume continues exactly, validation loss + loss curve, DDP on 2 CPU processes."""

import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from policies import datasets
from policies.checkpoint import load_checkpoint
from policies.config import POSE_DIM, base_preset
from policies.data import Episode, save_episode
from policies.errors import CheckpointError, DataError, ObservationError
from policies.synthetic import aliased_dataset
from policies.tokenizer import words
from policies.train import main as train_main
from policies.training import RunOptions, TrainConfig, TrainingSet, compute_normalization, train_base
from policies.transforms import Transforms, slot_objects

ROOT = Path(__file__).resolve().parents[2]


def _set(root: Path, task: str, instruction: str, objects: int, episodes: int, step_limit: int, seed: int = 0):
    """A demonstration set like sim.demos writes: arrays/episode_*.npz (the same names in every set) + demos.json."""
    (root / "arrays").mkdir(parents=True)
    for i, e in enumerate(aliased_dataset(episodes, seed=seed)):
        poses = np.tile(np.pad(e.objects, ((0, 0), (0, 1))), (1, objects)).astype(np.float32)
        save_episode(root / "arrays" / f"episode_{i:06d}.npz", Episode(e.state, e.executed, instruction, {}, poses))
    (root / "demos.json").write_text(json.dumps({"task": task, "instruction": instruction, "step_limit": step_limit,
                                                 "arm": "nova5", "action_rate_hz": 25.0}))
    return root / "arrays"


def test_every_catalogue_instruction_fits_the_default_and_a_short_limit_is_refused(tmp_path, capsys):
    from sim.tasks import TASK_NAMES, make_task

    longest = max(len(words(make_task(t).instruction)) for t in TASK_NAMES)
    assert longest <= base_preset("small").max_text_tokens
    data = _set(tmp_path / "t5", "T5", make_task("T5").instruction, 1, 2, 100)
    needed = len(words(make_task("T5").instruction))  # the refusal names what this data set needs
    common = ["--data", str(data), "--stage", "base", "--preset", "toy", "--steps", "1", "--batch-size", "2",
              "--no-progress", "--val-fraction", "0"]
    assert train_main(common + ["--save", str(tmp_path / "short.pt")]) == 2  # toy: 8 tokens
    err = capsys.readouterr().err
    assert "max_text_tokens = 8" in err and f"--max-text-tokens {needed}" in err
    assert train_main(common + ["--save", str(tmp_path / "ok.pt"), "--max-text-tokens", str(needed)]) == 0
    assert load_checkpoint(tmp_path / "ok.pt").base.cfg.max_text_tokens == needed


def test_the_shipped_checkpoint_keeps_its_own_text_limit():
    shipped = load_checkpoint(ROOT / "policies" / "checkpoints" / "r3_lowdim.pt")
    assert shipped.base.cfg.max_text_tokens == 16 and shipped.base.cfg.object_slots == 0
    assert base_preset("small").max_text_tokens != 16  # the default moved; the file's own config is what loads


def test_object_slots_pad_poses_and_mark_the_real_ones():
    poses = np.arange(14, dtype=np.float32)[None]
    slotted = slot_objects(poses, 3)
    assert slotted.shape == (1, 3 * POSE_DIM + 3)
    np.testing.assert_array_equal(slotted[0, :14], poses[0])
    np.testing.assert_array_equal(slotted[0, 14:21], 0)
    np.testing.assert_array_equal(slotted[0, 21:], [1, 1, 0])
    with pytest.raises(ObservationError, match="--object-slots 3"):
        slot_objects(np.zeros((1, 21), np.float32), 2)


def test_two_sets_train_one_model_that_keeps_each_tasks_instruction_and_step_limit(tmp_path):
    from stack.policy_setup import load_policy

    a = _set(tmp_path / "a", "R1", "lift the bowl twice then press", 1, 3, 120)
    b = _set(tmp_path / "b", "R3", "press the button three times", 2, 3, 240, seed=7)
    assert sorted(p.name for p in a.iterdir()) == sorted(p.name for p in b.iterdir())  # same file names
    save = tmp_path / "multi.pt"
    assert train_main(["--data", str(a.parent), str(b), "--stage", "base", "--save", str(save), "--preset", "toy",
                       "--steps", "3", "--batch-size", "4", "--no-progress", "--val-fraction", "0"]) == 0
    assert train_main(["--data", str(a), str(b), "--stage", "plugin", "--base", str(save), "--save",
                       str(tmp_path / "p.pt"), "--preset", "toy", "--steps", "2", "--batch-size", "4",
                       "--no-progress", "--val-fraction", "0"]) == 0
    loaded = load_checkpoint(tmp_path / "p.pt")
    assert loaded.base.cfg.object_slots == 2 and loaded.base.cfg.object_dim == 2 * (POSE_DIM + 1)
    assert loaded.meta["tasks"] == {"R1": {"instruction": "lift the bowl twice then press", "step_limit": 120},
                                    "R3": {"instruction": "press the button three times", "step_limit": 240}}
    r3 = load_policy(tmp_path / "p.pt", "R3")
    assert (r3.meta["instruction"], r3.step_limit()) == ("press the button three times", 240)
    assert load_policy(tmp_path / "p.pt", "R1").step_limit() == 120
    # one model takes either task's object count through the same slots
    from policies import Observation

    for task, width in (("R1", 7), ("R3", 14)):
        policy = load_policy(tmp_path / "p.pt", task)
        policy.runner.reset(policy.meta["instruction"])
        obs = Observation(state=np.zeros(7, np.float32), instruction=policy.meta["instruction"],
                          objects=np.zeros(width, np.float32))
        assert policy.runner.act(obs).shape == (8, 7)


def test_per_task_weights_set_how_often_each_task_is_drawn(tmp_path):
    sets = datasets.load_sets([_set(tmp_path / "a", "R1", "one", 1, 4, 100),
                               _set(tmp_path / "b", "R3", "two", 1, 2, 100, seed=3)])
    episodes = [e for s in sets for e in s.episodes]
    cfg = base_preset("toy", object_dim=POSE_DIM)
    norm = compute_normalization(episodes, cfg)
    for weights, share in (({"R1": 1.0, "R3": 1.0}, 0.5), ({"R1": 3.0, "R3": 1.0}, 0.75)):
        data = TrainingSet(episodes, cfg, Transforms(cfg, norm), datasets.episode_weights(sets, weights))
        rows = data.rows(np.random.default_rng(0), 20000)
        from_a = float(np.mean(rows < data.offsets[4]))
        assert abs(from_a - share) < 0.02, (weights, from_a)
    assert datasets.parse_weights("R1=3", ["R1", "R3"]) == {"R1": 3.0, "R3": 1.0}
    with pytest.raises(DataError, match="the data's tasks are"):
        datasets.parse_weights("R9=1", ["R1", "R3"])
    with pytest.raises(DataError, match="disagree on step_limit"):
        datasets.load_sets([_set(tmp_path / "c", "R1", "one", 1, 2, 100), _set(tmp_path / "d", "R1", "one", 1, 2, 80)])


def _stop_at(monkeypatch, step: int):
    import policies.engine as engine

    real = engine.step_generators

    def generators(seed, at, rank, device):
        if at == step:
            raise KeyboardInterrupt
        return real(seed, at, rank, device)

    monkeypatch.setattr(engine, "step_generators", generators)


def test_a_resumed_run_ends_with_the_uninterrupted_runs_weights(tmp_path, monkeypatch):
    episodes = aliased_dataset(4)
    cfg = base_preset("toy", object_dim=6)
    train = TrainConfig(steps=12, batch_size=4, warmup=2, progress=False, checkpoint_every=5)
    straight, _, losses = train_base(episodes, cfg, train, RunOptions(state_path=tmp_path / "a.last.pt"))
    state = tmp_path / "b.last.pt"
    _stop_at(monkeypatch, 7)
    with pytest.raises(KeyboardInterrupt):
        train_base(episodes, cfg, train, RunOptions(state_path=state, identity={"data": "x"}))
    monkeypatch.undo()
    assert torch.load(state, weights_only=True)["step"] == 5
    resumed, _, again = train_base(episodes, cfg, train, RunOptions(state_path=state, identity={"data": "x"},
                                                                    resume=True))
    assert again.resumed_at == 5 and len(again) == 12
    for (name, x), y in zip(straight.state_dict().items(), resumed.state_dict().values()):
        torch.testing.assert_close(y, x, rtol=0, atol=0, msg=name)
    assert again[5:] == losses[5:]
    with pytest.raises(CheckpointError, match="another data"):
        train_base(episodes, cfg, train, RunOptions(state_path=state, identity={"data": "y"}, resume=True))


def test_the_cli_writes_validation_loss_loss_curve_and_resume_state(tmp_path):
    data = _set(tmp_path / "s", "R3", "press", 1, 6, 100)
    save = tmp_path / "base.pt"
    args = ["--data", str(data), "--stage", "base", "--save", str(save), "--preset", "toy", "--steps", "6",
            "--batch-size", "4", "--no-progress", "--val-fraction", "0.34", "--val-every", "3",
            "--checkpoint-every", "3"]
    assert train_main(args) == 0
    meta = load_checkpoint(save).meta
    assert meta["val_loss"] > 0 and meta["samples_per_s"] > 0 and meta["processes"] == 1
    image = cv2.imread(str(tmp_path / "base.loss.png"))
    assert image is not None and image.shape[2] == 3 and image.std() > 0
    assert torch.load(tmp_path / "base.last.pt", weights_only=True)["step"] == 6
    assert train_main(args + ["--resume"]) == 0  # nothing left to do: the same weights again
    assert load_checkpoint(save).meta["resumed_at"] == 6
    assert train_main(args + ["--resume", "--lr", "1e-3"]) == 2  # other settings: refused


def test_torchrun_trains_on_two_cpu_processes_in_step(tmp_path):
    data = _set(tmp_path / "s", "R3", "press", 1, 4, 100)
    save = tmp_path / "ddp.pt"
    env = {**os.environ, "GLOO_SOCKET_IFNAME": "lo", "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2", "-m",
           "policies.train", "--data", str(data), "--stage", "base", "--save", str(save), "--preset", "toy",
           "--steps", "4", "--batch-size", "4", "--no-progress", "--val-fraction", "0"]
    done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    # the processes' weights are compared at the end; on failure the ranks' own words come before torchrun's summary
    assert done.returncode == 0, done.stderr[-8000:]
    assert "2 process(es)" in done.stdout
    assert load_checkpoint(save).meta["processes"] == 2


@pytest.mark.skipif(torch.cuda.is_available(), reason="a CUDA machine trains instead of refusing")
def test_device_cuda_without_a_gpu_is_refused_naming_the_flag(tmp_path, capsys):
    data = _set(tmp_path / "s", "R3", "press", 1, 2, 100)
    assert train_main(["--data", str(data), "--stage", "base", "--save", str(tmp_path / "c.pt"), "--preset", "toy",
                       "--steps", "1", "--no-progress", "--device", "cuda"]) == 2
    assert "--device cuda: this torch sees no CUDA device" in capsys.readouterr().err


def test_the_model_image_side_and_patch_are_flags_and_the_frames_stay_the_contract(tmp_path, capsys):
    (tmp_path / "s" / "arrays").mkdir(parents=True)
    for i, e in enumerate(aliased_dataset(3, seed=0, images=True, image_size=16)):
        save_episode(tmp_path / "s" / "arrays" / f"episode_{i:06d}.npz", e)
    save = tmp_path / "base.pt"
    args = ["--data", str(tmp_path / "s" / "arrays"), "--stage", "base", "--obs-mode", "images", "--save", str(save),
            "--preset", "toy", "--steps", "2", "--batch-size", "2", "--no-progress", "--val-fraction", "0"]
    assert train_main(args + ["--image-side", "8", "--image-patch", "2"]) == 0
    loaded = load_checkpoint(save)
    assert (loaded.base.cfg.image_size, loaded.base.cfg.image_patch) == (8, 2)  # the model's view: the flags
    assert loaded.base.cfg.tokens_per_camera == 16
    assert loaded.meta["image_contract"]["width"] == 16  # the frames' own size: what a run must show it
    assert train_main(args + ["--image-side", "10", "--image-patch", "4"]) == 2
    assert "image_size (10) must be a multiple of image_patch (4)" in capsys.readouterr().err
