"""Benchmark of the ActMem policy: plug-in size, inference cost per chunk, memory update cost vs episode length.

Prints figures, asserts nothing about time (a loaded machine is slower, not wrong). Calls are interleaved and
the fastest of --repeats rounds is reported, the least disturbed by other processes:
  1. plug-in parameters as a share of the base, at pi0.5's shape (counted on the meta device) and at the default
     "small" configuration;
  2. time per chunk of ActMem vs the base (PolicyRunner.act; and act + feed_executed), the same weights and noise;
  3. memory update cost per block after 10 and after 10,000 blocks of history (it should not grow).

  python benchmarks/bench_policy.py [--repeats 50] [--threads 1]
"""

from __future__ import annotations

import argparse
import os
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
GEMMA_EMBEDDING = 257_152 * 2048  # PaliGemma's token embedding; ours hashes words into 4,096 ids


def share(base_cfg, plugin_cfg, device: str) -> tuple[int, int]:
    with torch.device(device):
        base = FlowVLA(base_cfg)
        return ActMem(base, plugin_cfg).parameter_counts()


def timed(fns: dict[str, callable], repeats: int) -> dict[str, list[float]]:
    """Seconds per call of each function, INTERLEAVED (a, b, a, b, ...) so that load from other processes hits
    all of them alike; two warm-up rounds first."""
    times = {name: [] for name in fns}
    for round_ in range(repeats + 2):
        for name, fn in fns.items():
            start = time.perf_counter()
            fn()
            if round_ >= 2:
                times[name].append(time.perf_counter() - start)
    return times


def ratio(times: dict[str, list[float]], a: str, b: str) -> float:
    """min time(a) / min time(b): the least disturbed call of each (timeit's advice on a shared machine)."""
    return min(times[a]) / min(times[b])


def ms(times: list[float]) -> str:
    return f"{1e3 * min(times):.2f} ms"


def unit_norm(object_dim: int) -> Normalization:
    def unit(d: int) -> NormStats:
        return NormStats(np.zeros(d, np.float32), np.ones(d, np.float32))

    return Normalization(unit(7), unit(7), unit(object_dim) if object_dim else None)


def chunk_costs(obs_mode: str, repeats: int) -> dict[str, list[float]]:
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
    fns = {}
    for name, p in (("base", None), ("actmem", plugin)):
        runner = PolicyRunner(base, unit_norm(object_dim), p)
        runner.reset(obs.instruction)

        def act(runner=runner) -> None:
            runner.act(obs)
            runner.feed_executed(block, np.zeros_like(mask))  # nothing executed: the memory is left as it is

        def feed(runner=runner) -> None:
            runner.act(obs)
            runner.feed_executed(block, mask)

        fns[f"{name}_act"], fns[f"{name}_cycle"] = act, feed
    return timed(fns, repeats)


def memory_costs(history_blocks: tuple[int, ...], repeats: int) -> dict[str, list[float]]:
    cfg, pcfg = base_preset("small"), plugin_preset("small")
    torch.manual_seed(0)
    memory = ActMem(FlowVLA(cfg), pcfg).memory.eval()
    s = cfg.exec_steps
    g = torch.Generator().manual_seed(0)
    block = torch.randn(1, s, 7, generator=g)
    mask = torch.ones(1, s, dtype=torch.bool)
    fns = {}
    with torch.inference_mode():
        for blocks in history_blocks:
            state = memory.init_state(1, torch.float32, "cpu")
            done = 0
            while done < blocks:  # fast-forward with the chunked form, 1,000 blocks at a time (carried state)
                n = min(1000, blocks - done)
                _, state = memory(torch.randn(1, n * s, 7, generator=g), state)
                done += n
            fns[str(blocks)] = lambda state=state: memory(block, state, mask)
        return timed(fns, repeats)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--threads", type=int, default=1,
                        help="torch threads (default 1: as fast for these sizes, steadier on a shared 2-core CPU)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load average "
          f"{os.getloadavg()[0]:.1f}, {torch.get_num_threads()} torch threads, torch {torch.__version__}")

    print("\n1. plug-in parameters (Mamba-2 memory + history K/V + PreAction Expert)")
    extra, base = share(base_preset("pi05"), plugin_preset("pi05"), "meta")
    full = base + SIGLIP_SO400M + GEMMA_EMBEDDING
    print(f"  pi0.5 shape (18 layers, VLM 2048, AE 1024; d_m 1024, N 2, P 4): plug-in {extra / 1e6:.1f}M")
    print(f"    share of our pi0.5-shaped base ({base / 1e9:.2f}B, 4k hashed words, conv encoder): "
          f"{100 * extra / base:.2f}%")
    print(f"    share of pi0.5 with SigLIP-So400m and Gemma's embedding (~{full / 1e9:.2f}B): {100 * extra / full:.2f}%"
          "  (paper: 3.45%)")
    extra, base = share(base_preset("small"), plugin_preset("small"), "cpu")
    print(f"  default 'small' (6 layers, VLM 128, AE 64; d_m 128, N 2, P 4): plug-in {extra / 1e3:.0f}k of "
          f"{base / 1e3:.0f}k = {100 * extra / base:.1f}%  (a tiny VLM: the copied AE layers weigh more)")

    print("\n2. time per chunk, PolicyRunner on the 'small' config (n = 10 Euler steps, r = 0.4: 4 PAE + 6 AE)")
    print("   act: act() (+ a fully masked feed, which leaves the memory alone); cycle: act() + feed_executed(block)")
    for mode in ("lowdim", "images"):
        t = chunk_costs(mode, args.repeats)
        print(f"  {mode:6s}: act: base {ms(t['base_act'])}, ActMem {ms(t['actmem_act'])} "
              f"(x{ratio(t, 'actmem_act', 'base_act'):.3f}); cycle: base {ms(t['base_cycle'])}, "
              f"ActMem {ms(t['actmem_cycle'])} (x{ratio(t, 'actmem_cycle', 'base_cycle'):.3f})")

    print("\n3. memory update (one executed block of s = 10 actions continuing the carried state, d_m = 128, N = 2)")
    t = memory_costs((10, 10_000), args.repeats)
    print(f"  after 10 blocks: {ms(t['10'])}; after 10,000 blocks: {ms(t['10000'])} "
          f"(x{ratio(t, '10000', '10'):.3f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
