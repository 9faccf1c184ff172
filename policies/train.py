"""Command line: train the base VLA or the ActMem plug-in on episode files (format: policies/data.py).

A demonstration set's `demos.json` (written by `python -m sim.demos`, found in --data or its parent folder) is read
as plain JSON: its action rate sets the base's (unless --action-rate says otherwise, which must then agree), and its
task, instruction, step limit B and camera contract go into the checkpoint's meta, where evaluation finds them.

Several sets (--data A B ...) train one multi-task model: each keeps its task, instruction and B, tasks are drawn
with --task-weights (default equally). Runs on one process or, under `torchrun --nproc-per-node N -m
policies.train ...`, on N (DDP); --device cuda uses the GPU with bf16 autocast. Beside FILE.pt: FILE.last.pt (the
resume state, every --checkpoint-every steps; --resume continues from it) and FILE.loss.png (the loss curve).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
import torch.distributed as dist

from policies import datasets
from policies.checkpoint import load_checkpoint, save_checkpoint
from policies.config import ABLATIONS, OBS_MODES, POSE_DIM, base_preset, plugin_preset
from policies.curves import curve_path, write_loss_curve
from policies.engine import start_processes
from policies.training import RunOptions, TrainConfig, train_base, train_plugin
from stack.core import cli, defaults
from stack.core.errors import ConfigError

PRESETS = ("toy", "small", "pi05")


def _layers(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not comma-separated layer indices; fix: use e.g. 0,2,4") \
            from None


EXAMPLES = (
    "python -m policies.train --data runs/demos/r3/arrays --stage base --save runs/base.pt --preset small",
    "python -m policies.train --data runs/demos/r3/arrays --stage plugin --base runs/base.pt --save runs/actmem.pt "
    "--handover 0.4 --mamba-layers 2",
    "python -m policies.synthetic --out /tmp/toy && python -m policies.train --data /tmp/toy --stage base "
    "--save /tmp/toy.pt --preset toy --steps 50",
    "torchrun --nproc-per-node 2 -m policies.train --data runs/demos/r1/arrays runs/demos/r3/arrays --stage base "
    "--obs-mode images --save runs/multi_base.pt --task-weights R1=1,R3=2 --device cuda",
)


def parser() -> argparse.ArgumentParser:
    p = cli.parser("python -m policies.train", __doc__.splitlines()[0].removeprefix("Command line: ").capitalize()
                   + "\n\n" + " ".join(__doc__.split("\n\n")[1].split()), EXAMPLES)
    p.add_argument("--data", required=True, type=Path, metavar="DIR", nargs="+",
                   help="the training data: a demonstration set's arrays/ folder (python -m sim.demos --out DIR), "
                   "any folder of episode .npz files, or one .npz episode; several sets train one multi-task model")
    p.add_argument("--task-weights", metavar="T=W,..",
                   help="how often each task is drawn, e.g. R1=2,R3=1 (default: every task equally)")
    p.add_argument("--val-fraction", type=float, default=0.1, metavar="F",
                   help="share of each set's episodes held out for the validation loss (default 0.1; 0: none)")
    p.add_argument("--val-every", type=int, default=200, metavar="K", help="steps between validation losses "
                   "(default 200)")
    p.add_argument("--checkpoint-every", type=int, default=500, metavar="K",
                   help="steps between resume states FILE.last.pt (default 500)")
    p.add_argument("--resume", action="store_true", help="continue from FILE.last.pt (same data and settings)")
    p.add_argument("--device", default="cpu", metavar="DEV",
                   help="cpu, cuda (under torchrun: each process its LOCAL_RANK's GPU) or cuda:N (default cpu)")
    p.add_argument("--amp", action=argparse.BooleanOptionalAction, default=True,
                   help="bf16 autocast on CUDA (default on; no effect on the CPU)")
    p.add_argument("--stage", required=True, choices=("base", "plugin"),
                   help="base = the memoryless base VLA; plugin = ActMem's memory on a trained base (needs --base)")
    p.add_argument("--save", required=True, type=Path, metavar="FILE.pt", help="the checkpoint file to write")
    p.add_argument("--base", type=Path, metavar="FILE.pt", help="base checkpoint (required for --stage plugin)")
    p.add_argument("--preset", default="small", choices=PRESETS, help="model size preset (default: small)")
    p.add_argument("--steps", type=int, default=2000, metavar="N", help="optimizer steps (default 2000)")
    p.add_argument("--batch-size", type=int, default=64, metavar="N", help="samples per optimizer step (default 64)")
    p.add_argument("--episodes-per-batch", type=int, default=8, metavar="N",
                   help="plug-in: episodes whose memory runs per step (default 8)")
    p.add_argument("--lr", type=float, default=3e-4, metavar="LR", help="AdamW learning rate (default 3e-4)")
    cli.add_seed(p, detail="weight initialisation and batch sampling")
    p.add_argument("--threads", type=int, default=0, metavar="N", help="torch CPU threads (0: torch's default)")
    cli.add_progress(p)
    p.add_argument("--weights", choices=("float32", "float16"), default="float32",
                   help="storage of the checkpoint's weights (float16: half the file, e.g. to ship it)")
    g = p.add_argument_group("base (--stage base)")
    g.add_argument("--obs-mode", choices=OBS_MODES, default="lowdim",
                   help="what the base observes besides the joints: lowdim = object poses, images = the cameras "
                   "(default lowdim)")
    g.add_argument("--horizon", type=int, metavar="H", help="H, actions per chunk (default: the preset's)")
    g.add_argument("--exec-steps", type=int, metavar="S",
                   help="s, actions executed per query (the memory's block length; default: the preset's)")
    g.add_argument("--num-steps", type=int, metavar="N", help="n, Euler steps of the flow (default: the preset's)")
    g.add_argument("--max-text-tokens", type=int, metavar="N",
                   help="instruction words and marks the prefix holds (default: the preset's; small: 24, enough for "
                   "every task in the catalogue)")
    g.add_argument("--image-side", type=int, metavar="PX",
                   help="images: the square side the model resizes each camera frame to (default: the preset's; "
                   "small: 64); the demonstrations' own frame size stays the image contract")
    g.add_argument("--image-patch", type=int, metavar="PX",
                   help="images: the encoder's stride, (side / patch)^2 tokens per camera (default: the preset's; "
                   "small: 8)")
    g.add_argument("--object-slots", type=int, metavar="N",
                   help="lowdim: object poses padded to N slots with a presence mask (default: several tasks -> "
                   "their largest object count, one task -> its flat poses)")
    g.add_argument("--action-rate", type=float, metavar="HZ",
                   help="the rate the data's actions were recorded at "
                   f"(default: demos.json's, else {defaults.ACTION_RATE_HZ:g})")
    g = p.add_argument_group("plug-in (--stage plugin)")
    g.add_argument("--ablation", choices=ABLATIONS, default="full",
                   help="full = memory + PreAction Expert; no_memory = the PAE on the current context alone; no_pae "
                   "= the memory into the frozen action expert (default full)")
    g.add_argument("--handover", type=float, metavar="R", help="r in (0, 1]: the PAE's share of the flow time")
    g.add_argument("--mamba-layers", type=int, metavar="N", help="N, Mamba-2 layers of the memory")
    g.add_argument("--mamba-width", type=int, metavar="D", help="d_m, the memory's width")
    g.add_argument("--pae-depth", type=int, metavar="P", help="P, layers of the PAE (the PreAction Expert)")
    g.add_argument("--pae-layers", type=_layers, metavar="I,J,..",
                   help="AE layers to copy, e.g. 0,2,3,5 (default: evenly spaced)")
    g.add_argument("--history-tokens", type=int, metavar="K",
                   help="history K/V tokens projected from the memory state for each conditioned layer "
                   "(default: the preset's)")
    return p


def _overrides(args: argparse.Namespace, names: dict[str, str]) -> dict:
    return {field: getattr(args, arg) for arg, field in names.items() if getattr(args, arg) is not None}


def dataset_meta(data: str | Path) -> dict:
    """task, arm, instruction, step_limit, action_rate_hz and cameras from the set's demos.json, if there is one."""
    return datasets.read_demos_meta(data)


def _action_rate(args: argparse.Namespace, meta: dict) -> dict:
    recorded = meta.get("action_rate_hz")
    if args.action_rate is not None and recorded is not None and abs(args.action_rate - recorded) > 1e-9:
        raise ConfigError("--action-rate", f"{args.action_rate:g} Hz differs from the {recorded:g} Hz in the data's "
                          "demos.json: the chunks would run at the wrong speed", "drop --action-rate")
    rate = args.action_rate if args.action_rate is not None else recorded
    return {} if rate is None else {"action_rate_hz": float(rate)}


def _object_fields(args: argparse.Namespace, sets: list[datasets.DemoSet]) -> dict:
    widths = {e.objects.shape[1] for s in sets for e in s.episodes if e.objects is not None}
    if args.obs_mode == "images" or not widths:
        return {"object_dim": 0}
    slots = args.object_slots
    if slots is None and len(datasets.task_names(sets)) > 1:
        slots = max(widths) // POSE_DIM
    if slots:
        return {"object_slots": slots, "object_dim": slots * (POSE_DIM + 1)}
    if len(widths) > 1:
        raise ConfigError("--object-slots", f"the episodes' object poses differ in length {sorted(widths)}",
                          f"pass --object-slots {-(-max(widths) // POSE_DIM)} (one layout with a presence mask)")
    return {"object_dim": widths.pop()}


def _identity(stage: str, fingerprint: str, cfg, train: TrainConfig, val: list[int], world: int, extra=None) -> dict:
    """What a resumed run must match: the data, the model, the run's settings, the held-out split, the processes."""
    settings = {k: getattr(train, k) for k in ("steps", "batch_size", "episodes_per_batch", "lr", "seed", "warmup")}
    return {"stage": stage, "data": fingerprint, "config": json.dumps(cfg.to_dict(), sort_keys=True),
            "train": json.dumps(settings, sort_keys=True), "val": json.dumps(val), "processes": world,
            **(extra or {})}


@cli.command(parser)
def main(args: argparse.Namespace) -> int:
    if args.threads > 0:
        torch.set_num_threads(args.threads)
    procs = start_processes(args.device)
    try:
        return _train(args, procs)
    finally:
        if procs.world > 1 and dist.is_initialized():
            dist.destroy_process_group()


def _train(args: argparse.Namespace, procs) -> int:
    train = TrainConfig(steps=args.steps, batch_size=args.batch_size, episodes_per_batch=args.episodes_per_batch,
                        lr=args.lr, seed=args.seed, progress=args.progress, device=args.device, amp=args.amp,
                        checkpoint_every=args.checkpoint_every, val_every=args.val_every)
    sets = datasets.load_sets(args.data)
    tasks = datasets.task_names(sets)
    weights = datasets.parse_weights(args.task_weights, tasks)
    episodes = [e for s in sets for e in s.episodes]
    train_ids, val_ids = datasets.split(sets, args.val_fraction, args.seed)
    probability = datasets.episode_weights(sets, weights)[train_ids]
    data_meta = datasets.checkpoint_meta(sets)
    fingerprint = datasets.fingerprint(sets)
    state_path = args.save.with_name(args.save.stem + ".last.pt")
    options = dict(weights=probability, val_episodes=[episodes[i] for i in val_ids], procs=procs,
                   state_path=state_path, resume=args.resume)
    data = [str(p) for p in args.data] if len(args.data) > 1 else str(args.data[0])
    run_meta = {"data": data, "fingerprint": fingerprint, "seed": args.seed, "steps": args.steps,
                "processes": procs.world, "device": args.device, "weights": args.weights}
    if len(tasks) > 1:
        run_meta["task_weights"] = weights
    start = time.monotonic()
    if args.stage == "base":
        fields = _overrides(args, {"horizon": "horizon", "exec_steps": "exec_steps", "num_steps": "num_steps",
                                   "max_text_tokens": "max_text_tokens", "image_side": "image_size",
                                   "image_patch": "image_patch"})
        cfg = base_preset(args.preset, obs_mode=args.obs_mode, **_object_fields(args, sets),
                          **_action_rate(args, data_meta), **fields)
        if args.obs_mode == "images":
            data_meta["image_contract"] = datasets.image_contract(sets)
        run = RunOptions(**options, identity=_identity("base", fingerprint, cfg, train, val_ids, procs.world))
        model, norm, losses = train_base([episodes[i] for i in train_ids], cfg, train, run)
        meta = {**data_meta, "stage": "base", **run_meta}
        base, plugin = model, None
    else:
        if not args.base:
            raise ConfigError("--base", "--stage plugin needs --base, the base checkpoint",
                              "pass --base FILE.pt (train one with --stage base)")
        loaded = load_checkpoint(args.base)
        rate = _action_rate(args, data_meta).get("action_rate_hz", loaded.base.cfg.action_rate_hz)
        if abs(rate - loaded.base.cfg.action_rate_hz) > 1e-9:
            raise ConfigError("--data", f"the data's actions are at {rate:g} Hz, the base {args.base} was "
                              f"trained for {loaded.base.cfg.action_rate_hz:g} Hz",
                              "train the plug-in on the base's data")
        fields = _overrides(args, {
            "handover": "handover", "mamba_layers": "mamba_layers", "mamba_width": "mamba_width",
            "pae_depth": "pae_depth", "pae_layers": "pae_layers", "history_tokens": "history_tokens"})
        if args.pae_layers is not None:
            fields.setdefault("pae_depth", len(args.pae_layers))
        cfg = plugin_preset(args.preset, ablation=args.ablation, **fields)
        base_id = {"base": json.dumps(loaded.base.cfg.to_dict(), sort_keys=True),
                   "base_fingerprint": str(loaded.meta.get("fingerprint"))}
        run = RunOptions(**options, identity=_identity("plugin", fingerprint, cfg, train, val_ids, procs.world,
                                                       base_id))
        plugin, losses = train_plugin([episodes[i] for i in train_ids], loaded.base, loaded.norm, cfg, train, run)
        plugin_params, base_params = plugin.parameter_counts()
        if procs.main:
            print(f"plug-in parameters: {plugin_params} ({100 * plugin_params / base_params:.2f}% of the base)")
        meta = {**loaded.meta, **data_meta, "stage": "plugin", **run_meta, "base": str(args.base),
                "base_seed": loaded.meta.get("seed"), "base_steps": loaded.meta.get("steps"),
                "base_train_s": loaded.meta.get("train_s")}
        base, norm = loaded.base, loaded.norm
    if not procs.main:
        return 0
    final_val = losses.val[-1][1] if losses.val else None
    meta.update(train_s=round(time.monotonic() - start, 1),
                samples_per_s=round(losses.samples_per_s, 1) if len(losses) > losses.resumed_at else None,
                val_loss=final_val, resumed_at=losses.resumed_at)
    save_checkpoint(args.save, base, norm, plugin, meta=meta, weights=args.weights)
    curve = write_loss_curve(curve_path(args.save), losses, losses.val,
                             f"{args.stage} {', '.join(tasks)}: {args.steps} steps, {procs.world} process(es)")
    tail = losses[-50:] or [float("nan")]
    val = f", validation {final_val:.4f}" if final_val is not None else ""
    print(f"trained {args.stage} for {args.steps} steps in {time.monotonic() - start:.1f} s "
          f"(final loss {sum(tail) / len(tail):.4f}{val}; {losses.samples_per_s:.0f} samples/s on "
          f"{procs.world} process(es)); wrote {args.save}, {curve}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
