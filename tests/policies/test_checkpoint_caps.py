"""A hostile or damaged checkpoint cannot make the loader allocate absurd sizes: refused with a CheckpointError that
says why, before any weight is allocated."""

import time
from pathlib import Path

import pytest
import torch

from policies import checkpoint
from policies.checkpoint import FORMAT, load_checkpoint
from policies.config import BaseConfig
from policies.errors import CheckpointError
from sim.tasks import make_task
from stack.policy_setup import DEFAULT_CHECKPOINTS

SHIPPED = Path(__file__).resolve().parents[2] / "policies" / "checkpoints" / "r3_lowdim.pt"


def test_the_shipped_checkpoint_is_far_under_the_caps():
    loaded = load_checkpoint(SHIPPED)
    count = sum(p.numel() for p in loaded.base.parameters())
    assert count * 100 <= checkpoint.MAX_PARAMETERS and SHIPPED.stat().st_size * 100 <= checkpoint.MAX_FILE_BYTES


def test_a_config_asking_for_absurd_sizes_is_refused_before_allocating(tmp_path):
    huge = {**BaseConfig().to_dict(), "depth": 256, "vlm_width": 65536, "vlm_mlp": 65536}
    path = tmp_path / "hostile.pt"
    torch.save({"format": FORMAT, "base_config": huge, "base_state": {}, "plugin_config": None,
                "normalization": {}, "meta": {}}, path)
    start = time.perf_counter()
    with pytest.raises(CheckpointError, match="parameters, more than any policy here"):
        load_checkpoint(path)
    assert time.perf_counter() - start < 30  # counted on the meta device, not allocated


def test_a_checkpoint_missing_its_parts_is_called_damaged(tmp_path):
    path = tmp_path / "damaged.pt"
    torch.save({"format": FORMAT, "base_config": BaseConfig().to_dict()}, path)
    with pytest.raises(CheckpointError, match="without base_state, plugin_config, normalization, meta"):
        load_checkpoint(path)


def test_an_oversized_file_is_refused_unread(tmp_path, monkeypatch):
    monkeypatch.setattr(checkpoint, "MAX_FILE_BYTES", SHIPPED.stat().st_size - 1)
    with pytest.raises(CheckpointError, match="bytes, more than any policy checkpoint"):
        load_checkpoint(SHIPPED)


@pytest.mark.parametrize("task", sorted(DEFAULT_CHECKPOINTS))
def test_each_shipped_checkpoint_is_an_actmem_for_its_task(task):
    loaded = load_checkpoint(DEFAULT_CHECKPOINTS[task])
    assert loaded.plugin is not None and loaded.meta["task"] == task and loaded.meta["arm"] == "nova5"
    assert loaded.meta["instruction"] == make_task(task).instruction and 0 < loaded.meta["step_limit"] <= 600
