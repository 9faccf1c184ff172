"""The protocol's command-line side, used by `python -m stack.evaluate` (which stays the one front end)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from stack.core import cli
from stack.evaluation.plots import write_figures
from stack.evaluation.protocol import ProtocolConfig, run_protocol
from stack.evaluation.tables import markdown, summarize, write_tables
from stack.evaluation.variants import VARIANTS

PROTOCOL_FLAGS = ("variants", "train_seeds", "eval_seeds", "trials", "workers", "lockstep", "out", "checkpoint_dir",
                  "cluster")


def add_protocol_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("the paper's protocol (any of these, or several --task, runs it; docs/evaluation.md)")
    g.add_argument("--variants", nargs="+", metavar="V", choices=list(VARIANTS),
                   help=f"methods to compare (default actmem base; choices: {' '.join(VARIANTS)})")
    g.add_argument("--train-seeds", type=int, metavar="K", help="checkpoints per method, trained with seeds 0..K-1 "
                   "(default 1)")
    g.add_argument("--eval-seeds", type=int, metavar="E", help="evaluation seeds (default 1); eval seed e, trial k "
                   "runs episode seed --seed + 1000 e + k")
    g.add_argument("--trials", type=int, metavar="N", help="episodes per eval seed (default --episodes)")
    g.add_argument("--workers", type=int, metavar="W", help="local worker processes (default 2)")
    g.add_argument("--lockstep", type=int, metavar="L", help="episodes stepped together, one batched policy call per "
                   "query round (default 8)")
    cli.add_out(g, "the results: episodes.jsonl (appended per episode; a rerun skips what is done), summary.json/.md, "
                "success_*.png (default runs/eval)", required=False)
    g.add_argument("--checkpoint-dir", type=Path, metavar="DIR", help="trained checkpoints: DIR/<variant>/"
                   "<task>_seed<k>.pt or DIR/<variant>/seed<k>.pt (multi-task); the base variant uses actmem's")
    g.add_argument("--cluster", metavar="ADDRESS", help="run the shards on a Ray cluster (ray.init address; 'local': "
                   "a private one here) instead of local processes")


def wants_protocol(args: argparse.Namespace) -> bool:
    return len(args.task) > 1 or any(getattr(args, f, None) is not None for f in PROTOCOL_FLAGS)


def config_from(args: argparse.Namespace) -> ProtocolConfig:
    variants = tuple(args.variants) if args.variants else (("base",) if args.base_only else ("actmem", "base"))
    return ProtocolConfig(
        tasks=tuple(args.task), variants=variants, train_seeds=args.train_seeds or 1, eval_seeds=args.eval_seeds or 1,
        trials=args.trials or args.episodes, seed=args.seed, step_limit=args.step_limit, arm=args.arm,
        workers=args.workers or 2, lockstep=args.lockstep or 8, out=args.out or Path("runs/eval"),
        checkpoint_dir=args.checkpoint_dir, checkpoint=args.checkpoint, image_size=args.image_size)


def run(args: argparse.Namespace) -> int:
    from stack.core.errors import ConfigError

    if getattr(args, "policy_server", None):
        raise ConfigError("--policy-server", "the protocol runs local checkpoints", "drop --policy-server, or "
                          "evaluate the served policy alone (one --task, no protocol flags)")
    config = config_from(args)
    backend = None
    if args.cluster:
        from stack.evaluation.cluster import ray_backend

        backend = ray_backend(args.cluster, num_cpus=config.workers if args.cluster == "local" else None)
    result = run_protocol(config, backend, progress=args.progress)
    summary = summarize(result.records)
    files = write_tables(summary, config.out) + write_figures(summary, config.out)
    errors = [r["error"] for r in result.records if r.get("error")]
    rate = result.ran / result.wall_s if result.ran else 0.0
    if args.quiet:
        print("; ".join(f"{task} {row['label']} {row['successes']}/{row['episodes']}"
                        for task, e in summary.items() for row in e["variants"].values()))
    else:
        print(markdown(summary))
        print(f"{result.ran} episodes run ({rate:.2f} episodes/s), {result.skipped} already done; "
              f"wrote {', '.join(str(f) for f in files)}")
        for e in errors[:10]:
            print(f"  error: {e}")
        left_out = _left_out(summary, result.held)
        if left_out:
            print(f"{config.out / 'episodes.jsonl'} also holds {', '.join(left_out)}: not in these tables (name them "
                  f"in --task / --variants to include them; their episodes are not run again)")
    if args.json:
        rows: dict[str, list[dict]] = {}
        for r in result.records:
            rows.setdefault(r["policy"], []).append(r)
        args.json.write_text(json.dumps(rows, indent=2, default=list) + "\n")
    return 1 if errors else 0


def _left_out(summary: dict, held: set[tuple[str, str]]) -> list[str]:
    """Task/variant pairs with episodes in the folder that this run's summary (rewritten each run) leaves out."""
    shown = {(task, v) for task, entry in summary.items() for v in entry["variants"]}
    return [f"{v} on {task}" for task, v in sorted(held - shown)]
