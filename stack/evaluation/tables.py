"""Per-task tables: success with a 95 % Wilson interval (the paper's binomial setting: n trials, k successes), the
spread over train seeds, the mean tiered score, how the failed episodes ended; as JSON and as Markdown."""

from __future__ import annotations

import json
import math
import re
from collections import Counter
from pathlib import Path

import numpy as np

from safety.events import SafetyState
from stack.evaluation.variants import VARIANTS

Z95 = 1.959963984540054


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (sound at 0 % and 100 %, unlike the normal one)."""
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def how_it_ended(record: dict) -> str | None:
    """One failed episode's ending, as TaskOutcome.describe tells it: stopped by an error (its type: a SafetyStop is
    the supervisor's stop), a subgoal out of order (the tracker's violation), a safety state short of a stop, or out of
    steps at B, "(no subgoal met)" when not one was: the policy's own failure, before the memory could matter.
    None for a success."""
    if record["success"]:
        return None
    if record.get("stopped_by"):
        return record["stopped_by"]
    if record.get("error"):  # written before records had "stopped_by": its "seed S: Type: message"
        stopped_by = re.match(r"seed -?\d+: (\w+): ", record["error"])
        return stopped_by.group(1) if stopped_by else "error"
    if record.get("violation"):
        return "out of order"
    if record.get("safety_state") and not SafetyState(record["safety_state"]).moving_allowed:
        return f"safety {record['safety_state']}"
    return "out of steps (no subgoal met)" if record.get("matched") == 0 else "out of steps"


def summarize(records: list[dict]) -> dict:
    """{task: {"step_limit": B, "variants": {variant: row}}}, rows in the order variants first appear."""
    out: dict[str, dict] = {}
    for r in records:
        task = out.setdefault(r["task"], {"step_limit": None, "variants": {}})
        if r.get("step_limit"):
            task["step_limit"] = r["step_limit"]
        task["variants"].setdefault(r["variant"], []).append(r)
    for task in out.values():
        for name, rows in task["variants"].items():
            wins = sum(bool(r["success"]) for r in rows)
            per_seed = {}
            for r in rows:
                per_seed.setdefault(r["train_seed"], []).append(bool(r["success"]))
            rates = [float(np.mean(v)) for _, v in sorted(per_seed.items())]
            low, high = wilson(wins, len(rows))
            task["variants"][name] = {
                "label": VARIANTS[name].label if name in VARIANTS else name, "episodes": len(rows),
                "successes": wins, "success_rate": wins / len(rows), "wilson95": [low, high],
                "train_seed_rates": rates, "train_seed_std": float(np.std(rates)) if len(rates) > 1 else None,
                "mean_score": float(np.mean([r.get("score") or 0.0 for r in rows])),
                "errors": sum(r.get("error") is not None for r in rows),
                "failures": dict(Counter(e for e in map(how_it_ended, rows) if e).most_common()),
                "kernels": sorted({r["kernels"] for r in rows if r.get("kernels")})}
    return out


def markdown(summary: dict) -> str:
    parts = []
    for task, entry in summary.items():
        b = entry["step_limit"]
        parts.append(f"### {task} (B = {b} action steps)\n" if b else f"### {task}\n")
        parts.append("| method | success | 95 % Wilson | per train seed | mean score | episodes | errors | failures |")
        parts.append("|---|---|---|---|---|---|---|---|")
        for row in entry["variants"].values():
            low, high = row["wilson95"]
            seeds = " / ".join(f"{100 * x:.0f}" for x in row["train_seed_rates"])
            parts.append(f"| {row['label']} | {row['successes']}/{row['episodes']} ({100 * row['success_rate']:.1f} %)"
                         f" | {100 * low:.1f}..{100 * high:.1f} % | {seeds} % | {row['mean_score']:.3f} | "
                         f"{row['episodes']} | {row['errors']} | {_failure_words(row)} |")
        kernels = sorted({k for row in entry["variants"].values() for k in row.get("kernels", [])})
        if len(kernels) > 1:
            parts.append(f"\nMixed math kernels ({'; '.join(kernels)}): these rows do not compare episode for "
                         "episode; rerun them on one machine (or one ATEN_CPU_CAPABILITY).")
        elif kernels:
            parts.append(f"\nMath kernels: {kernels[0]}.")
        parts.append("")
    return "\n".join(parts)


def _failure_words(row: dict) -> str:
    return ", ".join(f"{n} {ending}" for ending, n in row.get("failures", {}).items()) or "-"


def write_tables(summary: dict, folder: Path) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    js, md = folder / "summary.json", folder / "summary.md"
    js.write_text(json.dumps(summary, indent=2) + "\n")
    md.write_text(markdown(summary))
    return [js, md]
