"""Benchmark of the ActMem policy: plug-in size, inference cost per chunk, memory update cost vs episode length.

Prints figures, asserts nothing about time (a loaded machine is slower, not wrong):
  1. plug-in parameters as a share of the base, at pi0.5's shape (counted on the meta device) and at the default
     "small" configuration;
  2. time per chunk of ActMem vs the base (PolicyRunner.act; and act + feed_executed), the same weights and noise;
  3. memory update cost per block after 10 and after 10,000 blocks of history (it should not grow).

  python benchmarks/bench_policy.py [--repeats 30] [--threads N]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np
import torch

from policies import Observation, PolicyRunner
from policies.base.model import FlowVLA
from policies.config import base_preset, plugin_preset
from policies.plugin.actmem import ActMem
from policies.transforms import Normalization, NormStats

SIGLIP_SO400M = 0.43e9  # pi0.5's vision tower (approximate published size); our stand-in is a small conv encoder
GEMMA_EMBEDDING = 257_152 * 2048  # PaliGemma's token embedding; our prefix uses 257 byte tokens


def share(base_cfg, plugin_cfg, device: str) -> tuple[int, int]:
    with torch.device(device):
        base = FlowVLA(base_cfg)
        return ActMem(base, plugin_cfg).parameter_counts()


def timed(fn, repeats: int) -> float:
    """Median seconds per call, after two warm-up calls."""
    fn(), fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def unit_norm(object_dim: int) -> Normalization:
    def unit(d: int) -> NormStats:
        return NormStats(np.zeros(d, np.float32), np.ones(d, np.float32))

    return Normalization(unit(7), unit(7), unit(object_dim) if object_dim else None)


def chunk_costs(obs_mode: str, repeats: int) -> dict[str, float]:
    object_dim = 12 if obs_mode == "lowdim" else 0
    cfg = base_preset("small", obs_mode=obs_mode, object_dim=object_dim)
    torch.manual_seed(0)
    base = FlowVLA(cfg).eval()
    plugin = ActMem(base, plugin_preset("small")).eval()
    rng = np.random.default_rng(0)
    images = {c: rng.integers(0, 255, (cfg.image_size, cfg.image_size, 3), dtype=np.uint8) for c in ("head", "wrist")}
    obs = Observation(images=images if obs_mode == "images" else {}, state=np.zeros(7, np.float32),
                      instruction="press the button three times",
                      objects=np.zeros(object_dim, np.float32) if object_dim else None)
    block, mask = np.zeros((cfg.exec_steps, 7), np.float32), np.ones(cfg.exec_steps, bool)
    out = {}
    for name, p in (("base", None), ("actmem", plugin)):
        runner = PolicyRunner(base, unit_norm(object_dim), p)
        runner.reset(obs.instruction)

        def act_only() -> None:
            runner.act(obs)
            runner._awaiting_feed = False  # time act() alone: skip the protocol's feed in this loop

        def act_and_feed() -> None:
            runner.act(obs)
            runner.feed_executed(block, mask)

        out[f"{name}_act"] = timed(act_only, repeats)
        out[f"{name}_cycle"] = timed(act_and_feed, repeats)
    return out


def memory_costs(history_blocks: tuple[int, ...], repeats: int) -> dict[int, float]:
    cfg, pcfg = base_preset("small"), plugin_preset("small")
    torch.manual_seed(0)
    memory = ActMem(FlowVLA(cfg), pcfg).memory.eval()
    s = cfg.exec_steps
    g = torch.Generator().manual_seed(0)
    out = {}
    with torch.inference_mode():
        for blocks in history_blocks:
            state = memory.init_state(1, torch.float32, "cpu")
            done = 0
            while done < blocks:  # fast-forward with the chunked form, 1,000 blocks at a time (carried state)
                n = min(1000, blocks - done)
                _, state = memory(torch.randn(1, n * s, 7, generator=g), state)
                done += n
            block = torch.randn(1, s, 7, generator=g)
            mask = torch.ones(1, s, dtype=torch.bool)
            out[blocks] = timed(lambda: memory.update(state, block, mask), repeats)
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    print(f"machine: {platform.processor() or platform.machine()}, {torch.get_num_threads()} torch threads, "
          f"torch {torch.__version__}")

    print("\n1. plug-in parameters (Mamba-2 memory + history K/V + PreAction Expert)")
    extra, base = share(base_preset("pi05"), plugin_preset("pi05"), "meta")
    full = base + SIGLIP_SO400M + GEMMA_EMBEDDING
    print(f"  pi0.5 shape (18 layers, VLM 2048, AE 1024; d_m 1024, N 2, P 4): plug-in {extra / 1e6:.1f}M")
    print(f"    share of our pi0.5-shaped base ({base / 1e9:.2f}B, byte tokens, conv encoder): {100 * extra / base:.2f}%")
    print(f"    share of pi0.5 with SigLIP-So400m and Gemma's embedding (~{full / 1e9:.2f}B): {100 * extra / full:.2f}%"
          "  (paper: 3.45%)")
    extra, base = share(base_preset("small"), plugin_preset("small"), "cpu")
    print(f"  default 'small' (6 layers, VLM 128, AE 64; d_m 128, N 2, P 4): plug-in {extra / 1e3:.0f}k of "
          f"{base / 1e3:.0f}k = {100 * extra / base:.1f}%  (a tiny VLM: the copied AE layers weigh more)")

    print("\n2. time per chunk, PolicyRunner on the 'small' config (n = 10 Euler steps, r = 0.4: 4 PAE + 6 AE)")
    for mode in ("lowdim", "images"):
        c = chunk_costs(mode, args.repeats)
        print(f"  {mode:6s}: base act {1e3 * c['base_act']:.2f} ms, ActMem act {1e3 * c['actmem_act']:.2f} ms "
              f"(x{c['actmem_act'] / c['base_act']:.3f}); with feed_executed: base {1e3 * c['base_cycle']:.2f} ms, "
              f"ActMem {1e3 * c['actmem_cycle']:.2f} ms (x{c['actmem_cycle'] / c['base_cycle']:.3f})")

    print("\n3. memory update (one executed block of s = 10 actions, recurrent step form)")
    m = memory_costs((10, 10_000), args.repeats)
    print(f"  after 10 blocks: {1e3 * m[10]:.3f} ms; after 10,000 blocks: {1e3 * m[10_000]:.3f} ms "
          f"(ratio {m[10_000] / m[10]:.3f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
