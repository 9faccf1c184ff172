"""Mamba-2: the chunked SSD form, the recurrent step and the carried state must agree exactly."""

import torch
from hypothesis import given
from hypothesis import strategies as st

from policies.mamba2 import Mamba2, Mamba2State, segsum, ssd_chunked


def make(chunk: int = 4, seed: int = 0, d_conv: int = 4) -> Mamba2:
    torch.manual_seed(seed)
    return Mamba2(d_model=8, d_state=4, headdim=4, d_conv=d_conv, chunk=chunk).double()


def steps(layer: Mamba2, u: torch.Tensor, state: Mamba2State, mask: torch.Tensor | None = None):
    ys = []
    for t in range(u.shape[1]):
        y, state = layer.step(u[:, t], state, None if mask is None else mask[:, t])
        ys.append(y)
    return torch.stack(ys, dim=1), state


def close(a: torch.Tensor, b: torch.Tensor) -> bool:
    return torch.allclose(a, b, atol=1e-12, rtol=1e-10)


def test_segsum_matches_its_definition():
    x = torch.randn(5, dtype=torch.double)
    out = segsum(x)
    for i in range(5):
        for j in range(5):
            want = x[j + 1 : i + 1].sum() if i >= j else torch.tensor(float("-inf"), dtype=torch.double)
            assert torch.allclose(out[i, j], want)


def test_ssd_equals_naive_scan():
    torch.manual_seed(1)
    b, t, h, p, n = 2, 7, 3, 2, 4
    x, bb, cc = torch.randn(b, t, h, p), torch.randn(b, t, h, n), torch.randn(b, t, h, n)
    a = -torch.rand(b, t, h)
    x, bb, cc, a = x.double(), bb.double(), cc.double(), a.double()
    init = torch.randn(b, h, p, n, dtype=torch.double)
    y, final = ssd_chunked(x, a, bb, cc, chunk=3, initial=init)
    state, ys = init, []
    for i in range(t):
        state = torch.exp(a[:, i])[..., None, None] * state + x[:, i, :, :, None] * bb[:, i, :, None, :]
        ys.append((state * cc[:, i, :, None, :]).sum(-1))
    assert close(y, torch.stack(ys, 1)) and close(final, state)


@given(length=st.integers(1, 13), chunk=st.integers(1, 6), seed=st.integers(0, 3))
def test_chunked_equals_recurrent(length, chunk, seed):
    layer = make(chunk, seed)
    u = torch.randn(2, length, 8, dtype=torch.double, generator=torch.Generator().manual_seed(seed))
    start = layer.init_state(2, torch.double, u.device)
    y_chunk, s_chunk = layer(u, start)
    y_step, s_step = steps(layer, u, start)
    assert close(y_chunk, y_step)
    assert close(s_chunk.ssm, s_step.ssm) and close(s_chunk.conv, s_step.conv)


@given(split=st.integers(0, 11), d_conv=st.integers(1, 5))
def test_two_halves_with_carried_state_equal_one_pass(split, d_conv):
    layer = make(chunk=3, d_conv=d_conv)
    u = torch.randn(3, 11, 8, dtype=torch.double)
    start = layer.init_state(3, torch.double, u.device)
    y_all, s_all = layer(u, start)
    y1, s1 = layer(u[:, :split], start)
    y2, s2 = layer(u[:, split:], s1)
    assert close(torch.cat([y1, y2], 1), y_all)
    assert close(s2.ssm, s_all.ssm) and close(s2.conv, s_all.conv)


@given(bits=st.lists(st.booleans(), min_size=1, max_size=10), seed=st.integers(0, 5))
def test_masked_steps_do_not_exist(bits, seed):
    """With padding anywhere, outputs at real steps and the final state equal a run over the real steps only."""
    layer = make(chunk=4, seed=seed)
    mask = torch.tensor([bits, bits[::-1]])
    u = torch.randn(2, len(bits), 8, dtype=torch.double)
    u[~mask] = float("nan")  # padded content must never reach anything
    start = layer(torch.randn(2, 3, 8, dtype=torch.double), layer.init_state(2, torch.double, u.device))[1]
    y, s = layer(u, start, mask)
    y_step, s_step = steps(layer, u, start, mask)
    assert close(y, y_step) and close(s.ssm, s_step.ssm) and close(s.conv, s_step.conv)
    assert torch.all(y[~mask] == 0)
    for b in range(2):
        one = Mamba2State(start.conv[b : b + 1], start.ssm[b : b + 1])
        y_ref, s_ref = layer(u[b : b + 1, mask[b]], one)
        assert close(y[b, mask[b]], y_ref[0])
        assert close(s.ssm[b], s_ref.ssm[0]) and close(s.conv[b], s_ref.conv[0])


def test_fully_masked_block_keeps_the_state():
    layer = make()
    start = layer(torch.randn(1, 5, 8, dtype=torch.double), layer.init_state(1, torch.double, "cpu"))[1]
    _, s = layer(torch.randn(1, 4, 8, dtype=torch.double), start, torch.zeros(1, 4, dtype=torch.bool))
    assert torch.equal(s.ssm, start.ssm) and torch.equal(s.conv, start.conv)


def test_gradients_flow_through_the_chunked_form():
    layer = make(chunk=3)
    u = torch.randn(2, 10, 8, dtype=torch.double, requires_grad=True)
    y, s = layer(u, layer.init_state(2, torch.double, u.device))
    (y.square().sum() + s.ssm.square().sum()).backward()
    assert u.grad is not None and torch.isfinite(u.grad).all() and u.grad.abs().sum() > 0
    for name, p in layer.named_parameters():
        assert p.grad is not None and torch.isfinite(p.grad).all(), name
        assert p.grad.abs().sum() > 0, f"no gradient reaches {name}"


def test_state_size_does_not_grow_with_history():
    layer = make()
    start = layer.init_state(1, torch.double, "cpu")
    _, short = layer(torch.randn(1, 4, 8, dtype=torch.double), start)
    _, long = layer(torch.randn(1, 400, 8, dtype=torch.double), start)
    assert short.ssm.shape == long.ssm.shape and short.conv.shape == long.conv.shape


def test_initialisation_follows_mamba2():
    layer = make()
    dt = torch.nn.functional.softplus(layer.dt_bias)
    a = torch.exp(layer.A_log)
    assert torch.all((dt >= 1e-4 - 1e-12) & (dt <= 0.1 + 1e-9))
    assert torch.all((a >= 1.0) & (a <= 16.0))
    assert torch.all(layer.D == 1.0)
