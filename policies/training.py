"""Training loops: the base (flow matching on every step) and the plug-in (frozen base, tau in [0, r]).

Data are normalised once into tensors (`TrainingSet`); each step draws a batch with a seeded NumPy generator and
noise from a seeded torch generator, so a run is reproducible from its seed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from tqdm import tqdm

from policies.base.interface import ObsBatch
from policies.base.model import FlowVLA
from policies.config import CAMERAS, BaseConfig, PluginConfig, check_int
from policies.data import Episode, chunk_target, query_steps
from policies.errors import DataError, PolicyConfigError
from policies.plugin.actmem import ActMem
from policies.transforms import Normalization, NormStats, Transforms


@dataclass(frozen=True)
class TrainConfig:
    steps: int = 2000
    batch_size: int = 64  # chunks per step
    episodes_per_batch: int = 8  # plug-in: episodes whose memory is run per step (queries are drawn from them)
    lr: float = 3e-4
    weight_decay: float = 1e-4
    warmup: int = 100
    grad_clip: float = 1.0
    seed: int = 0
    progress: bool = True

    def __post_init__(self) -> None:
        check_int("TrainConfig", "steps", self.steps, 1, 10**9)
        check_int("TrainConfig", "batch_size", self.batch_size, 1, 10**6)
        check_int("TrainConfig", "episodes_per_batch", self.episodes_per_batch, 1, 10**6)
        check_int("TrainConfig", "warmup", self.warmup, 0, 10**9)
        if not 0.0 < self.lr < 1.0:
            raise PolicyConfigError(f"TrainConfig.lr must be in (0, 1), got {self.lr}")


def compute_normalization(episodes: Sequence[Episode], cfg: BaseConfig) -> Normalization:
    objects = None
    if cfg.obs_mode == "lowdim" and cfg.object_dim > 0:
        objects = NormStats.from_data(np.concatenate([e.objects for e in episodes]))
    return Normalization(
        state=NormStats.from_data(np.concatenate([e.state for e in episodes])),
        actions=NormStats.from_data(np.concatenate([e.executed for e in episodes])),
        objects=objects,
    )


class TrainingSet:
    """Episodes as flat per-step arrays plus normalised chunk targets and per-episode executed sequences."""

    def __init__(self, episodes: Sequence[Episode], cfg: BaseConfig, transforms: Transforms) -> None:
        _check_episodes(episodes, cfg)
        self.cfg, self.transforms = cfg, transforms
        self.lengths = np.array([e.length for e in episodes])
        self.offsets = np.concatenate([[0], np.cumsum(self.lengths)[:-1]])
        self.states = np.concatenate([e.state for e in episodes])
        self.instructions = [e.instruction for e in episodes for _ in range(e.length)]
        self.images = None
        if cfg.obs_mode == "images":
            self.images = {cam: np.concatenate([e.images[cam] for e in episodes]) for cam in CAMERAS}
        self.objects = np.concatenate([e.objects for e in episodes]) if cfg.object_dim > 0 else None
        targets = [chunk_target(e.executed, t, cfg.horizon) for e in episodes for t in range(e.length)]
        self.targets = transforms.actions_in(np.stack([a for a, _ in targets]))
        self.target_mask = torch.as_tensor(np.stack([m for _, m in targets]))
        longest = int(self.lengths.max())
        self.executed = torch.zeros(len(episodes), longest, 7)
        self.executed_mask = torch.zeros(len(episodes), longest, dtype=torch.bool)
        for i, e in enumerate(episodes):
            self.executed[i, : e.length] = transforms.actions_in(e.executed)
            self.executed_mask[i, : e.length] = True

    def observations(self, rows: np.ndarray) -> ObsBatch:
        images = None if self.images is None else {cam: frames[rows] for cam, frames in self.images.items()}
        objects = None if self.objects is None else self.objects[rows]
        return self.transforms.batch(self.states[rows], [self.instructions[r] for r in rows], images, objects)


def _check_episodes(episodes: Sequence[Episode], cfg: BaseConfig) -> None:
    if not episodes:
        raise DataError("no training episodes")
    for i, e in enumerate(episodes):
        if cfg.obs_mode == "images" and not e.images:
            raise DataError(f"episode {i} has no images but BaseConfig.obs_mode is 'images'; use obs_mode 'lowdim'")
        if cfg.obs_mode == "lowdim" and cfg.object_dim > 0:
            if e.objects is None or e.objects.shape[1] != cfg.object_dim:
                got = None if e.objects is None else e.objects.shape[1]
                raise DataError(f"episode {i} has objects of length {got}, BaseConfig.object_dim is {cfg.object_dim}")


def _optimise(params: list[torch.nn.Parameter], train: TrainConfig, loss_fn, desc: str) -> list[float]:
    """AdamW with linear warm-up and cosine decay to 10%; gradient clipping; a tqdm bar showing the loss."""
    opt = torch.optim.AdamW(params, lr=train.lr, weight_decay=train.weight_decay)

    def schedule(step: int) -> float:
        if step < train.warmup:
            return (step + 1) / train.warmup
        progress = (step - train.warmup) / max(1, train.steps - train.warmup)
        return 0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * progress))

    sched = torch.optim.lr_scheduler.LambdaLR(opt, schedule)
    losses = []
    bar = tqdm(range(train.steps), desc=desc, disable=not train.progress, dynamic_ncols=True)
    for step in bar:
        loss = loss_fn(step)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(params, train.grad_clip)
        opt.step()
        sched.step()
        losses.append(float(loss.detach()))
        if step % 10 == 0:
            bar.set_postfix(loss=f"{np.mean(losses[-50:]):.4f}")
    return losses


def train_base(
    episodes: Sequence[Episode], cfg: BaseConfig, train: TrainConfig
) -> tuple[FlowVLA, Normalization, list[float]]:
    """Train the memoryless base on every step of every episode. Returns (model in eval mode, stats, losses)."""
    norm = compute_normalization(episodes, cfg)
    data = TrainingSet(episodes, cfg, Transforms(cfg, norm))
    with torch.random.fork_rng():
        torch.manual_seed(train.seed)
        model = FlowVLA(cfg)
    model.train()
    rng, gen = np.random.default_rng(train.seed), torch.Generator().manual_seed(train.seed)
    total = int(data.lengths.sum())

    def loss_fn(_: int) -> torch.Tensor:
        rows = rng.integers(0, total, size=train.batch_size)
        return model.loss(data.observations(rows), data.targets[rows], data.target_mask[rows], gen)

    losses = _optimise(list(model.parameters()), train, loss_fn, "base")
    return model.eval(), norm, losses


def train_plugin(
    episodes: Sequence[Episode], base: FlowVLA, norm: Normalization, cfg: PluginConfig, train: TrainConfig
) -> tuple[ActMem, list[float]]:
    """Train Mamba + PAE (or the ablation's branch) with the base frozen, on queries t = 0, s, 2s, ..."""
    data = TrainingSet(episodes, base.cfg, Transforms(base.cfg, norm))
    with torch.random.fork_rng():
        torch.manual_seed(train.seed)
        model = ActMem(base, cfg)
    model.train()
    rng, gen = np.random.default_rng(train.seed), torch.Generator().manual_seed(train.seed)
    s = base.cfg.exec_steps

    def loss_fn(_: int) -> torch.Tensor:
        picked = rng.choice(len(data.lengths), size=min(train.episodes_per_batch, len(data.lengths)), replace=False)
        queries = np.array([(i, t) for i, e in enumerate(picked) for t in query_steps(int(data.lengths[e]), s)])
        queries = queries[rng.permutation(len(queries))[: train.batch_size]]
        local, t = queries[:, 0], queries[:, 1]
        rows = data.offsets[picked[local]] + t
        with torch.no_grad():
            prefix = base.encode_prefix(data.observations(rows))
        m = None
        if model.memory is not None:
            executed = data.executed[picked]
            outputs, _ = model.memory(executed, model.memory.init_state(len(picked), executed.dtype, executed.device),
                                      data.executed_mask[picked])
            before = outputs[torch.as_tensor(local), torch.as_tensor(np.maximum(t - 1, 0))]
            m = torch.where(torch.as_tensor(t > 0)[:, None], before, 0.0)  # m_t from executed[:t]; 0 at t = 0
        return model.loss(prefix, data.targets[rows], data.target_mask[rows], m, gen)

    losses = _optimise(model.plugin_parameters(), train, loss_fn, f"plugin ({cfg.ablation})")
    return model.eval(), losses
