"""The memoryless base: prefix K/V per layer, the expert's attention wiring, adaRMS, Euler sampling, the loss."""

import dataclasses

import pytest
import torch

from policies.base.expert import ExpertBlock
from policies.base.interface import KV, ObsBatch
from policies.base.model import FlowVLA
from policies.config import base_preset


def perturb(prefix, layer: int):
    layers = list(prefix.layers)
    kv = layers[layer]
    layers[layer] = KV(kv.k, kv.v + 1.0, kv.mask)
    return dataclasses.replace(prefix, layers=tuple(layers))


def test_prefix_has_one_kv_per_layer_and_the_expected_tokens(toy_base, toy_cfg, make_batch):
    prefix = toy_base.encode_prefix(make_batch(toy_cfg))
    assert len(prefix.layers) == toy_cfg.depth
    tokens = toy_cfg.max_text_tokens + 1 + 1  # text, state, objects
    for kv in prefix.layers:
        assert kv.k.shape == (2, toy_cfg.num_kv_heads, tokens, toy_cfg.head_dim) and kv.v.shape == kv.k.shape
        assert kv.mask.shape == (2, tokens)


def test_expert_layer_l_reads_vlm_layer_l(toy_base, toy_cfg, make_batch, randomize, noise):
    randomize(toy_base)
    prefix = toy_base.encode_prefix(make_batch(toy_cfg))
    x, tau = noise(toy_cfg), torch.full((2,), 0.3, dtype=torch.float64)
    v = toy_base.velocity(x, tau, prefix)
    for layer in range(toy_cfg.depth):
        assert not torch.allclose(toy_base.velocity(x, tau, perturb(prefix, layer)), v), f"layer {layer} is not read"


def test_padded_text_positions_change_nothing(toy_base, toy_cfg, make_batch, randomize, noise):
    randomize(toy_base)
    batch = make_batch(toy_cfg)
    junk = batch.text.clone()
    junk[~batch.text_mask] = 99
    other = dataclasses.replace(batch, text=junk)
    x, tau = noise(toy_cfg), torch.full((2,), 0.5, dtype=torch.float64)
    v = toy_base.velocity(x, tau, toy_base.encode_prefix(batch))
    assert torch.allclose(toy_base.velocity(x, tau, toy_base.encode_prefix(other)), v, atol=1e-12)
    words = dataclasses.replace(batch, text=torch.where(batch.text_mask, batch.text + 1, batch.text))
    assert not torch.allclose(toy_base.velocity(x, tau, toy_base.encode_prefix(words)), v)


def test_fresh_expert_block_is_the_identity():
    block = ExpertBlock(width=16, mlp=32, heads=2, kv_heads=1, head_dim=8).double()
    h, cond = torch.randn(2, 5, 16, dtype=torch.double), torch.randn(2, 16, dtype=torch.double)
    prefix = KV(torch.randn(2, 1, 3, 8, dtype=torch.double), torch.randn(2, 1, 3, 8, dtype=torch.double),
                torch.ones(2, 3, dtype=torch.bool))
    assert torch.equal(block(h, cond, prefix, None), h)


def test_zero_valued_extra_kv_leaves_the_velocity_unchanged(toy_base, toy_cfg, make_batch, randomize, noise):
    randomize(toy_base)
    prefix = toy_base.encode_prefix(make_batch(toy_cfg))
    x, tau = noise(toy_cfg), torch.full((2,), 0.2, dtype=torch.float64)
    shape = (2, toy_cfg.num_kv_heads, 3, toy_cfg.head_dim)
    mask = torch.ones(2, 3, dtype=torch.bool)
    zero = [KV(torch.randn(shape, dtype=torch.double), torch.zeros(shape, dtype=torch.double), mask)] * toy_cfg.depth
    some = [KV(torch.randn(shape, dtype=torch.double), torch.randn(shape, dtype=torch.double), mask)] * toy_cfg.depth
    v = toy_base.velocity(x, tau, prefix)
    assert torch.equal(toy_base.velocity(x, tau, prefix, zero), v)
    assert not torch.allclose(toy_base.velocity(x, tau, prefix, some), v)


def test_action_tokens_attend_bidirectionally(toy_base, toy_cfg, make_batch, randomize, noise):
    randomize(toy_base)
    prefix = toy_base.encode_prefix(make_batch(toy_cfg))
    x, tau = noise(toy_cfg), torch.full((2,), 0.6, dtype=torch.float64)
    later = x.clone()
    later[:, -1] += 1.0
    assert not torch.allclose(toy_base.velocity(later, tau, prefix)[:, 0], toy_base.velocity(x, tau, prefix)[:, 0])


def test_sample_is_n_euler_steps_at_tau_i_over_n(toy_base, toy_cfg, make_batch, randomize, noise):
    randomize(toy_base)
    prefix = toy_base.encode_prefix(make_batch(toy_cfg))
    x = noise(toy_cfg)
    seen = []
    original = toy_base.velocity

    def spy(x_, tau, prefix_, extra=None):
        seen.append(float(tau[0]))
        return original(x_, tau, prefix_, extra)

    toy_base.velocity = spy
    chunk = toy_base.sample(prefix, x)
    del toy_base.velocity
    n = toy_cfg.num_steps
    assert seen == pytest.approx([i / n for i in range(n)])
    want = x
    for i in range(n):
        want = want + toy_base.velocity(want, torch.full((2,), i / n, dtype=torch.float64), prefix) / n
    assert torch.allclose(chunk, want, atol=1e-12)


def test_loss_is_the_flow_matching_error_over_valid_positions(toy_base, toy_cfg, make_batch, randomize):
    randomize(toy_base)
    batch = make_batch(toy_cfg)
    actions = torch.randn(2, toy_cfg.horizon, 7, dtype=torch.double)
    mask = torch.ones(2, toy_cfg.horizon, dtype=torch.bool)
    mask[0, 5:] = False
    loss = toy_base.loss(batch, actions, mask, torch.Generator().manual_seed(3))
    g = torch.Generator().manual_seed(3)
    eps = torch.randn(actions.shape, generator=g, dtype=torch.double)
    u = torch.rand(2, generator=g, dtype=torch.double)
    tau = 1.0 - (u.pow(1 / 1.5) * 0.999 + 0.001)  # pi0's Beta(1.5, 1) time, in the tau = 1 - t convention
    x = (1 - tau)[:, None, None] * eps + tau[:, None, None] * actions
    err = (toy_base.velocity(x, tau, toy_base.encode_prefix(batch)) - (actions - eps)).pow(2).mean(-1)
    assert torch.allclose(loss, err[mask].mean(), atol=1e-12)
    assert not torch.allclose(loss, err.mean())


def test_image_path_at_toy_size(make_batch, randomize, noise):
    cfg = base_preset("toy", obs_mode="images")
    torch.manual_seed(0)
    model = randomize(FlowVLA(cfg).double())
    batch = make_batch(cfg)
    prefix = model.encode_prefix(batch)
    assert prefix.layers[0].k.shape[2] == 2 * cfg.tokens_per_camera + cfg.max_text_tokens + 1
    x, tau = noise(cfg), torch.full((2,), 0.1, dtype=torch.float64)
    v = model.velocity(x, tau, prefix)
    wrist = batch.images.clone()
    wrist[:, 1] = -wrist[:, 1]
    assert not torch.allclose(model.velocity(x, tau, model.encode_prefix(dataclasses.replace(batch, images=wrist))), v)
    swapped = batch.images.flip(1)
    swapped_batch = dataclasses.replace(batch, images=swapped)
    assert not torch.allclose(model.velocity(x, tau, model.encode_prefix(swapped_batch)), v)
    with pytest.raises(ValueError, match="2 cameras"):
        model.encode_prefix(dataclasses.replace(batch, images=batch.images[:, :1]))


def test_lowdim_objects_enter_the_prefix(toy_base, toy_cfg, make_batch, randomize, noise):
    randomize(toy_base)
    batch = make_batch(toy_cfg)
    x, tau = noise(toy_cfg), torch.full((2,), 0.1, dtype=torch.float64)
    v = toy_base.velocity(x, tau, toy_base.encode_prefix(batch))
    moved = dataclasses.replace(batch, objects=batch.objects + 1.0)
    assert not torch.allclose(toy_base.velocity(x, tau, toy_base.encode_prefix(moved)), v)
    with pytest.raises(ValueError, match="objects"):
        toy_base.encode_prefix(ObsBatch(None, batch.text, batch.text_mask, batch.state, None))
