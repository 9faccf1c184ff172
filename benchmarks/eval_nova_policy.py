"""The policy on the real-arm path, measured: an image-mode checkpoint on the Nova emulator (wall clock, the real
cameras' path) judged by the emulator's own judge, beside the same checkpoint and seed on the twin.

    python benchmarks/eval_nova_policy.py --checkpoint policies/checkpoints/r3_images.pt --seeds 1000 1001 1002 [--rtc]

For each held-out seed:
1. the emulator as its own process, as a controller and two IP cameras would be other boxes:
   `python -m sim.nova_controller --task R3 --seed S --cameras-port 0 --cameras-size WxH --stats-json FILE`
   (W x H: the checkpoint's image contract, so the streams are the size its demonstrations were rendered at);
2. `stack.run --robot nova --source policy --task R3 --seed S --checkpoint CK --camera head=URL --camera wrist=URL`
   against it (run_episode in this process, the command's own path: a worker thread, the wall clock, RTC with
   --rtc), then the emulator is stopped (SIGTERM) and its judge's {"task": {success, score, events}} read back;
3. the same checkpoint and seed on the twin (`stack.run --robot sim`: simulated time, inline, judged by the task
   over the first B action steps; `--twin-delay MS` models an inference delay there, `--twin-delay measured` the
   Nova run's median query time, to tell the latency's share of a gap from the cameras' and the emulator's).

Prints one row per seed (emulator and twin success/score/events, the Nova run's missed ticks, servo lateness,
query times, stale ticks, camera frame age) and the totals. Success on the emulator is the twin's strict rule: its
judge's success and the stack's supervisor never stopped the arm (the emulator's judge sees only the task). What
differs between the judges: the emulator's watches its twin from its start until it is stopped (the tail of the
last chunk after step B too, at most H - s actions); the twin's stops at step B. `--json FILE` writes the rows.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

from sim.nova_controller.process import start_emulator, stop_emulator  # noqa: E402
from safety.events import SafetyState  # noqa: E402
from stack.core.settings import from_dict  # noqa: E402
from stack.config import RunConfig  # noqa: E402
from stack.policy_setup import load_policy, pin_policy_threads  # noqa: E402
from stack.run import build_parser, config_from_args, run_episode  # noqa: E402

HOST = "127.0.0.1"


def stop_and_read(process: subprocess.Popen, stats: Path) -> dict:
    try:
        stop_emulator(process, timeout=20)
    except subprocess.TimeoutExpired:
        raise SystemExit("the emulator did not stop within 20 s of SIGTERM") from None
    return json.loads(stats.read_text())


def nova_episode(args, policy, seed: int, folder: Path) -> tuple[dict, dict]:
    """(the emulator's stats, the Nova run's figures) for one seed."""
    stats_path = folder / f"emulator_{seed}.json"
    process, ports = start_emulator("--task", args.task, "--seed", str(seed), "--cameras-port", "0", "--cameras-size",
                                    f"{args.size[0]}x{args.size[1]}", "--cameras-fps", str(args.cameras_fps),
                                    "--stats-json", str(stats_path), "--power-on-s", "0.2", "--enable-s", "0.05")
    if "cameras" not in ports:
        process.kill()
        raise SystemExit("the emulator serves no cameras")
    try:
        url = f"http://{HOST}:{ports['cameras']}"
        argv = ["--robot", "nova", "--source", "policy", "--task", args.task, "--seed", str(seed), "--checkpoint",
                str(args.checkpoint), "--host", HOST, "--dashboard-port", str(ports["dashboard"]), "--feedback-port",
                str(ports["feedback"]), "--camera", f"head={url}/head.mjpg", "--camera", f"wrist={url}/wrist.mjpg",
                "--config", str(folder / "nova.toml"), "--log-dir", str(folder / "logs")]
        argv += ["--rtc"] if args.rtc else []
        argv += ["--base-only"] if args.base_only else []
        argv += ["--step-limit", str(args.step_limit)] if args.step_limit else []
        start = time.perf_counter()
        result = run_episode(config_from_args(build_parser().parse_args(argv)), policy)
        wall = time.perf_counter() - start
    finally:
        stats = stop_and_read(process, stats_path)
    timing, source = result.report.timing, result.source
    ages = source.observe.ages_s
    return stats, {
        "finished": bool(result.report.finished), "safety": result.supervisor.state.value, "ticks": int(timing.ticks),
        "missed": int(timing.missed), "late_p99_ms": timing.late_p99_s * 1e3, "wall_s": wall,
        "queries": len(source.query_s), "query_p50_ms": float(np.median(source.query_s)) * 1e3,
        "query_max_ms": max(source.query_s) * 1e3, "stale_ticks": int(result.execution.stale_ticks),
        "frame_age_p50_ms": float(np.median(ages)) * 1e3 if ages else float("nan"),
        "emulator_late_cycles": stats.get("late_cycles"), "log": str(result.log.path) if result.log else ""}


def twin_episode(args, policy, seed: int, delay_ms: float) -> dict:
    size = {"width": args.size[0], "height": args.size[1]}
    config = from_dict(RunConfig, {
        "seed": seed, "cameras": size, "log": {"enabled": False},
        "policy": {"source": "policy", "task": args.task, "checkpoint": str(args.checkpoint),
                   "step_limit": args.step_limit, "base_only": args.base_only},
        "execution": {"inference_delay_s": min(delay_ms, 2000.0) / 1000.0, "realtime_chunking": args.rtc}})
    task = run_episode(config, policy).task
    return {"success": bool(task.success), "score": float(task.score), "events": list(task.events),
            "safety": task.safety_state, "delay_ms": delay_ms}


def build_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--checkpoint", type=Path, required=True, help="an image-mode checkpoint")
    parser.add_argument("--task", default="R3")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1000, 1001, 1002], help="held-out seeds (>= 1000)")
    parser.add_argument("--rtc", action="store_true", help="real-time chunking on both sides")
    parser.add_argument("--base-only", action="store_true", help="run the checkpoint's memoryless base alone")
    parser.add_argument("--step-limit", type=int, default=0, metavar="B", help="default: the checkpoint's B")
    parser.add_argument("--twin-delay", default="0", metavar="MS|measured",
                        help="model this inference delay on the twin (default 0: the chunk at once; measured: the "
                        "Nova run's median query time for that seed)")
    parser.add_argument("--cameras-fps", type=float, default=30.0, help="the emulator's camera rate (default 30)")
    parser.add_argument("--feedback-timeout", type=float, default=0.5, metavar="S",
                        help="the Nova driver's and watchdog's feedback timeout (default 0.5 s: slack for a shared "
                        "machine; the stack's default is 0.1)")
    parser.add_argument("--json", type=Path, metavar="FILE", help="write the rows here")
    parser.add_argument("--keep", type=Path, metavar="DIR", help="keep the logs and emulator stats here")
    return parser.parse_args(argv)


def main(argv=None) -> int:
    args = build_args(argv)
    pin_policy_threads()
    policy = load_policy(args.checkpoint, args.task, base_only=args.base_only, seed=args.seeds[0])
    if policy.obs_mode != "images":
        print(f"--checkpoint: {args.checkpoint} is a {policy.obs_mode} checkpoint; the real-arm path needs an "
              "image-mode one (python -m policies.train --obs-mode images)", file=sys.stderr)
        return 2
    if args.twin_delay != "measured":
        try:
            delay = float(args.twin_delay)
        except ValueError:
            delay = -1.0
        if not 0 <= delay <= 2000:
            print(f"--twin-delay: {args.twin_delay!r} is not a delay in [0, 2000] ms; use e.g. 80, or measured",
                  file=sys.stderr)
            return 2
    if min(args.seeds) < 1000:
        print(f"note: seeds below 1000 may be training layouts (demonstrations use 0..99); got {args.seeds}")
    contract = policy.meta.get("image_contract") or {}
    args.size = (int(contract.get("width", 64)), int(contract.get("height", 64)))
    if args.keep is None:
        with tempfile.TemporaryDirectory(prefix="eval_nova_policy_") as scratch:
            return measure(args, policy, Path(scratch))
    args.keep.mkdir(parents=True, exist_ok=True)
    return measure(args, policy, args.keep)


def measure(args, policy, folder: Path) -> int:
    (folder / "nova.toml").write_text(f"[nova]\nfeedback_timeout_s = {args.feedback_timeout}\nenable_timeout_s = 5.0\n"
                                      f"[safety.watchdog]\nfeedback_timeout_s = {args.feedback_timeout}\n")
    unit = "" if args.twin_delay == "measured" else " ms"
    print(f"{policy.describe()}; task {args.task}; streams {args.size[0]}x{args.size[1]} at {args.cameras_fps:g} "
          f"fps; RTC {'on' if args.rtc else 'off'}; twin delay {args.twin_delay}{unit}; load average "
          f"{os.getloadavg()[0]:.1f}", flush=True)
    rows = []
    print("| seed | emulator: success, score, events; stack's safety | twin: success, score, events | "
          "twin delay (ms) | missed / ticks | late p99 (ms) | queries, p50 / max (ms) | stale ticks | "
          "frame age p50 (ms) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for seed in args.seeds:
        stats, nova = nova_episode(args, policy, seed, folder)
        judged = stats["task"]
        # the strict rule, as the twin's: the judge's success, and the supervisor never stopped the arm
        judged["strict_success"] = bool(judged["success"]) and SafetyState(nova["safety"]).moving_allowed
        delay = nova["query_p50_ms"] if args.twin_delay == "measured" else float(args.twin_delay)
        twin = twin_episode(args, policy, seed, delay)
        rows.append({"seed": seed, "emulator": judged, "nova": nova, "twin": twin})
        print(f"| {seed} | {judged['strict_success']}, {judged['score']:.2f}, {' '.join(judged['events']) or '-'}; "
              f"{nova['safety']} | "
              f"{twin['success']}, {twin['score']:.2f}, {' '.join(twin['events']) or '-'} | {delay:.0f} | "
              f"{nova['missed']} / {nova['ticks']} | {nova['late_p99_ms']:.1f} | {nova['queries']}, "
              f"{nova['query_p50_ms']:.0f} / {nova['query_max_ms']:.0f} | {nova['stale_ticks']} | "
              f"{nova['frame_age_p50_ms']:.0f} |", flush=True)
    n = len(rows)
    emulator_ok = sum(r["emulator"]["strict_success"] for r in rows)
    twin_ok = sum(r["twin"]["success"] for r in rows)
    agree = sum(r["emulator"]["strict_success"] == r["twin"]["success"] for r in rows)
    print(f"emulator (wall clock, judged by the controller): {emulator_ok}/{n} success, mean score "
          f"{np.mean([r['emulator']['score'] for r in rows]):.3f}; twin (simulated time): {twin_ok}/{n}, mean score "
          f"{np.mean([r['twin']['score'] for r in rows]):.3f}; the two agree on {agree}/{n} seeds; missed ticks "
          f"{sum(r['nova']['missed'] for r in rows)} of {sum(r['nova']['ticks'] for r in rows)}; load average "
          f"{os.getloadavg()[0]:.1f}" + (f"; logs and emulator stats in {folder}" if args.keep else ""))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
