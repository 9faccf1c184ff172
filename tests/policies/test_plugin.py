"""The ActMem plug-in: exact equivalences with the base, the handover, frozen parameters, ablations, size."""

import dataclasses

import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from policies.base.interface import KV, ExpertParts, ObsBatch, run_expert
from policies.base.model import FlowVLA
from policies.config import base_preset, plugin_preset
from policies.plugin.actmem import ActMem
from policies.tokenizer import tokenize


def plugin_cfg(**kw):
    return plugin_preset("toy", **kw)


def memory_of(plugin: ActMem, b: int = 2, seed: int = 5) -> torch.Tensor | None:
    """m_t after a random executed history."""
    if plugin.memory is None:
        return None
    g = torch.Generator().manual_seed(seed)
    history = torch.randn(b, 12, 7, generator=g, dtype=torch.float64)
    _, state = plugin.memory(history, plugin.memory.init_state(b, torch.float64, history.device))
    return state.m


@pytest.mark.parametrize("ablation", ["full", "no_memory", "no_pae"])
def test_r_zero_reproduces_the_base_exactly(toy_base, toy_cfg, make_batch, randomize, noise, ablation):
    randomize(toy_base, seed=1)
    plugin = randomize(ActMem(toy_base, plugin_cfg(handover=0.0, ablation=ablation)).double(), seed=2)
    prefix = toy_base.encode_prefix(make_batch(toy_cfg))
    x = noise(toy_cfg)
    assert torch.equal(plugin.sample(prefix, x, memory_of(plugin)), toy_base.sample(prefix, x))


@given(r=st.floats(0.0, 1.0), ablation=st.sampled_from(["full", "no_pae"]))
def test_fresh_plugin_copying_every_layer_reproduces_the_base_for_any_r(r, ablation):
    cfg = base_preset("toy", object_dim=6)
    torch.manual_seed(0)
    base = FlowVLA(cfg).double().eval()
    with torch.no_grad():  # a "fine-tuned" base: every modulation path active
        for name, p in base.named_parameters():
            if "mod." in name:
                p.normal_(0.0, 0.3)
    plugin = ActMem(base, plugin_cfg(handover=r, ablation=ablation, pae_depth=3, pae_layers=(0, 1, 2))).double()
    torch.manual_seed(1)
    ids, mask = tokenize("press", cfg.max_text_tokens)
    batch = ObsBatch(None, torch.as_tensor(ids)[None].repeat(2, 1), torch.as_tensor(mask)[None].repeat(2, 1),
                     torch.randn(2, 7, dtype=torch.double), torch.randn(2, 6, dtype=torch.double))
    prefix = base.encode_prefix(batch)
    x = torch.randn(2, cfg.horizon, 7, dtype=torch.double)
    with torch.no_grad():
        assert torch.allclose(plugin.sample(prefix, x, memory_of(plugin)), base.sample(prefix, x), atol=1e-12, rtol=0)


def test_trained_history_path_changes_the_chunk_only_before_handover(toy_base, toy_cfg, make_batch, randomize, noise):
    """With history values != 0 the chunk depends on m; the handover continues the same state with the AE."""
    randomize(toy_base, seed=1)
    plugin = randomize(ActMem(toy_base, plugin_cfg(handover=0.4)).double(), seed=3)
    prefix = toy_base.encode_prefix(make_batch(toy_cfg))
    x, m = noise(toy_cfg), memory_of(plugin)
    chunk = plugin.sample(prefix, x, m)
    assert not torch.allclose(chunk, plugin.sample(prefix, x, memory_of(plugin, seed=6)))
    history = plugin.history_kv(m)
    want = x
    for i in range(10):
        tau = torch.full((2,), i / 10, dtype=torch.float64)
        v = plugin.pae.velocity(want, tau, prefix, history) if i < 4 else toy_base.velocity(want, tau, prefix)
        want = want + v / 10
    assert plugin.pae_steps == 4
    assert torch.allclose(chunk, want, atol=1e-12)


def test_pae_blocks_read_the_prefix_of_their_source_layers(toy_base, toy_cfg, make_batch, randomize, noise):
    randomize(toy_base, seed=1)
    plugin = ActMem(toy_base, plugin_cfg()).double()
    assert plugin.pae.source_layers == (0, 2)
    prefix = toy_base.encode_prefix(make_batch(toy_cfg))
    x, tau = noise(toy_cfg), torch.full((2,), 0.1, dtype=torch.float64)
    parts = toy_base.expert_parts()
    shallow = ExpertParts(parts.embed, parts.time, [parts.blocks[0], parts.blocks[2]], parts.head)
    v = plugin.pae.velocity(x, tau, prefix, None)
    assert torch.equal(v, run_expert(shallow, (0, 2), x, tau, prefix))

    def shifted(layer):
        layers = list(prefix.layers)
        layers[layer] = KV(layers[layer].k, layers[layer].v + 1.0, layers[layer].mask)
        return dataclasses.replace(prefix, layers=tuple(layers))

    assert torch.equal(plugin.pae.velocity(x, tau, shifted(1), None), v)
    assert not torch.allclose(plugin.pae.velocity(x, tau, shifted(0), None), v)
    assert not torch.allclose(plugin.pae.velocity(x, tau, shifted(2), None), v)


def test_base_is_frozen_and_only_the_plugin_trains(toy_base, toy_cfg, make_batch, noise):
    plugin = ActMem(toy_base, plugin_cfg()).double()
    assert all(not p.requires_grad for p in toy_base.parameters())
    assert all(p.requires_grad for p in plugin.plugin_parameters())
    prefix = toy_base.encode_prefix(make_batch(toy_cfg))
    mask = torch.ones(2, toy_cfg.horizon, dtype=torch.bool)
    loss = plugin.loss(prefix, noise(toy_cfg, seed=9), mask, memory_of(plugin), torch.Generator().manual_seed(0))
    loss.backward()
    assert all(p.grad is None for p in toy_base.parameters())
    assert all(p.grad is not None for p in plugin.pae.parameters())
    plugin.train()
    assert plugin.training and not toy_base.training


def test_no_pae_trains_the_memory_branch_through_the_frozen_ae(toy_base, toy_cfg, make_batch, noise, randomize):
    plugin = randomize(ActMem(toy_base, plugin_cfg(ablation="no_pae")).double(), seed=4)
    assert plugin.pae is None and len(plugin.history.keys) == toy_cfg.depth
    prefix = toy_base.encode_prefix(make_batch(toy_cfg))
    mask = torch.ones(2, toy_cfg.horizon, dtype=torch.bool)
    loss = plugin.loss(prefix, noise(toy_cfg, seed=9), mask, memory_of(plugin), torch.Generator().manual_seed(0))
    loss.backward()
    assert all(p.grad is not None for p in plugin.plugin_parameters())
    assert all(p.grad is None for p in toy_base.parameters())


def test_ablation_structure():
    base = FlowVLA(base_preset("toy"))
    full, no_mem, no_pae = (ActMem(base, plugin_cfg(ablation=a)) for a in ("full", "no_memory", "no_pae"))
    assert full.memory is not None and full.pae is not None and len(full.history.keys) == 2
    assert no_mem.memory is None and no_mem.history is None and no_mem.history_kv(None) is None
    assert no_pae.pae is None and no_pae.memory is not None
    with pytest.raises(ValueError, match="m=None"):
        full.history_kv(None)


def test_plugin_state_dict_excludes_the_base_and_round_trips(toy_base, randomize):
    plugin = randomize(ActMem(toy_base, plugin_cfg()).double(), seed=2)
    state = plugin.plugin_state_dict()
    assert state and not any(k.startswith("base.") for k in state)
    other = ActMem(toy_base, plugin_cfg()).double()
    other.load_plugin_state_dict(state)
    assert all(torch.equal(a, b) for a, b in zip(other.plugin_state_dict().values(), state.values()))
    with pytest.raises(ValueError, match="do not match"):
        ActMem(toy_base, plugin_cfg(mamba_layers=3)).double().load_plugin_state_dict(state)


def test_parameter_counts_add_up(toy_base):
    plugin = ActMem(toy_base, plugin_cfg())
    extra, base = plugin.parameter_counts()
    parts = (plugin.memory, plugin.history, plugin.pae)
    assert extra == sum(p.numel() for part in parts for p in part.parameters())
    assert base == sum(p.numel() for p in toy_base.parameters())


def test_paper_shape_plugin_is_the_papers_size():
    """At pi0.5's shape (built on the meta device: no memory used) the plug-in has the paper's size.

    The paper's 3.45% of pi0.5 (~3.3B) is ~114M parameters. Our pi0.5-shaped base lacks SigLIP and Gemma's
    257k-token embedding (byte tokens, a small conv encoder), so its share of OUR base is larger.
    """
    with torch.device("meta"):
        base = FlowVLA(base_preset("pi05"))
        plugin = ActMem(base, plugin_preset("pi05"))
    extra, total = plugin.parameter_counts()
    assert 2.0e9 < total < 2.6e9
    assert 100e6 < extra < 130e6
    assert 0.03 < extra / (total + 0.43e9 + 257_152 * 2048) < 0.05


def test_memory_whole_history_equals_blocks_equals_steps():
    """Training (one pass over the episode), the runner (block by block) and streaming (action by action) agree."""
    torch.manual_seed(0)
    plugin = ActMem(FlowVLA(base_preset("toy")), plugin_cfg()).double()
    memory = plugin.memory
    blocks = torch.randn(2, 5, 4, 7, dtype=torch.float64)
    mask = torch.ones(2, 5, 4, dtype=torch.bool)
    mask[1, 4, 2:] = False  # the last block cut short
    by_block = by_step = memory.init_state(2, torch.float64, blocks.device)
    for i in range(5):
        _, by_block = memory(blocks[:, i], by_block, mask[:, i])
        for j in range(4):
            by_step = memory.step(by_step, blocks[:, i, j], mask[:, i, j])
    _, whole = memory(blocks.flatten(1, 2), memory.init_state(2, torch.float64, blocks.device), mask.flatten(1, 2))
    for state in (by_block, by_step):
        assert torch.allclose(state.m, whole.m, atol=1e-12)
        for a, b in zip(state.layers, whole.layers):
            assert torch.allclose(a.ssm, b.ssm, atol=1e-12) and torch.allclose(a.conv, b.conv, atol=1e-12)
    _, empty = memory(blocks[:, 0], whole, torch.zeros(2, 4, dtype=torch.bool))
    assert torch.equal(empty.m, whole.m)
    assert not torch.allclose(memory(blocks[:, 0], whole)[1].m, whole.m)


@pytest.mark.parametrize("r, steps", [(0.0, 0), (0.05, 1), (0.3, 3), (0.35, 4), (0.4, 4), (0.6, 6), (1.0, 10)])
def test_pae_steps_are_the_euler_steps_before_r(r, steps):
    assert plugin_cfg(handover=r).pae_steps(10) == steps
