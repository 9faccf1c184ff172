"""The prefix "VLM": camera patches, instruction words, robot state (and object poses) -> per-layer K/V.

A small stand-in for PaliGemma with the same contract: the prefix attends within itself only (bidirectional,
padding masked), and layer l's keys/values are kept for action-expert layer l. The last layer only produces
K/V (its output would feed nothing), so it has no output projection or MLP.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from policies.base.interface import KV, ObsBatch, PrefixKV
from policies.base.layers import QKV, GatedMLP, RMSNorm, attention, merge_heads
from policies.config import STATE_DIM, BaseConfig
from policies.tokenizer import TEXT_VOCAB



class ImageEncoder(nn.Module):
    """A small conv encoder shared by the cameras: (N, 3, S, S) -> (N, (S/patch)^2, width) patch tokens."""

    def __init__(self, channels: int, width: int, patch: int) -> None:
        super().__init__()
        self.stem = nn.Conv2d(3, channels, kernel_size=3, padding=1)
        self.patchify = nn.Conv2d(channels, width, kernel_size=patch, stride=patch)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        x = self.patchify(F.gelu(self.stem(images)))
        return x.flatten(2).transpose(1, 2)


class VLMLayer(nn.Module):
    def __init__(self, cfg: BaseConfig, last: bool) -> None:
        super().__init__()
        self.norm = RMSNorm(cfg.vlm_width)
        self.qkv = QKV(cfg.vlm_width, cfg.num_heads, cfg.num_kv_heads, cfg.head_dim)
        self.last = last
        if not last:
            self.out = nn.Linear(cfg.num_heads * cfg.head_dim, cfg.vlm_width, bias=False)
            self.mlp_norm = RMSNorm(cfg.vlm_width)
            self.mlp = GatedMLP(cfg.vlm_width, cfg.vlm_mlp)

    def forward(self, h: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, KV]:
        q, k, v = self.qkv(self.norm(h))
        kv = KV(k, v, mask)
        if self.last:
            return h, kv
        h = h + self.out(merge_heads(attention(q, k, v, mask)))
        return h + self.mlp(self.mlp_norm(h)), kv


class PrefixEncoder(nn.Module):
    """Token layout: [head patches | wrist patches] (images mode) | instruction words | state | objects (lowdim mode)."""

    def __init__(self, cfg: BaseConfig, num_cameras: int) -> None:
        super().__init__()
        self.cfg = cfg
        width = cfg.vlm_width
        self.images = cfg.obs_mode == "images"
        self.num_cameras = num_cameras if self.images else 0
        self.objects = cfg.obs_mode == "lowdim" and cfg.object_dim > 0
        if self.images:
            self.image_encoder = ImageEncoder(cfg.encoder_channels, width, cfg.image_patch)
        self.text_embed = nn.Embedding(TEXT_VOCAB, width, padding_idx=0)
        self.state_proj = nn.Linear(STATE_DIM, width)
        if self.objects:
            self.object_proj = nn.Linear(cfg.object_dim, width)
        length = self.num_cameras * cfg.tokens_per_camera + cfg.max_text_tokens + 1 + int(self.objects)
        self.position = nn.Parameter(torch.randn(length, width) * 0.02)
        self.layers = nn.ModuleList(VLMLayer(cfg, last=i == cfg.depth - 1) for i in range(cfg.depth))

    def tokens(self, batch: ObsBatch) -> tuple[torch.Tensor, torch.Tensor]:
        """The prefix tokens (B, T, width) with positions added, and their validity mask (B, T)."""
        b = batch.batch_size
        parts, masks = [], []
        if self.images:
            if batch.images is None or batch.images.shape[1] != self.num_cameras:
                got = None if batch.images is None else tuple(batch.images.shape)
                raise ValueError(f"this prefix expects images of {self.num_cameras} cameras, got {got}")
            cams = batch.images.flatten(0, 1)
            patches = self.image_encoder(cams).reshape(b, -1, self.cfg.vlm_width)
            parts.append(patches)
            masks.append(torch.ones(patches.shape[:2], dtype=torch.bool, device=patches.device))
        parts.append(self.text_embed(batch.text))
        masks.append(batch.text_mask)
        parts.append(self.state_proj(batch.state)[:, None])
        masks.append(torch.ones(b, 1, dtype=torch.bool, device=batch.state.device))
        if self.objects:
            if batch.objects is None:
                raise ValueError(f"this prefix expects objects of length {self.cfg.object_dim}, got None")
            parts.append(self.object_proj(batch.objects)[:, None])
            masks.append(torch.ones(b, 1, dtype=torch.bool, device=batch.state.device))
        return torch.cat(parts, dim=1) + self.position, torch.cat(masks, dim=1)

    def forward(self, batch: ObsBatch) -> PrefixKV:
        h, mask = self.tokens(batch)
        kvs = []
        for layer in self.layers:
            h, kv = layer(h, mask)
            kvs.append(kv)
        return PrefixKV(tuple(kvs))
