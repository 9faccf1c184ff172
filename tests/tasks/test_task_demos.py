"""`python -m sim.demos`: the step limit formula, and a toy demonstration set written by parallel workers through the
MCAP recorder into a dataset whose training arrays equal an inline rollout of the same seeds."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from logs.dataset import Dataset
from policies.data import load_episodes
from sim.demos import main, step_limit
from sim.experts.rollout import RolloutConfig, run_expert


@given(st.lists(st.integers(1, 2000), min_size=1, max_size=60))
def test_step_limit_is_the_rounded_up_95th_percentile_capped_at_600(lengths):
    limit = step_limit(lengths)
    q95 = float(np.quantile(lengths, 0.95))
    assert limit % 20 == 0 and limit <= 600
    if q95 <= 580:
        assert q95 <= limit < q95 + 20  # the next multiple of 20 at or above the 95th percentile
    else:
        assert limit == 600
    assert step_limit(list(lengths) + [max(lengths)] * 3) >= limit  # more long demos never lower it


def test_step_limit_examples_from_the_formula():
    assert step_limit([100] * 20) == 100
    assert step_limit([101] * 20) == 120
    assert step_limit(list(range(200, 300))) == 20 * math.ceil(np.quantile(range(200, 300), 0.95) / 20) == 300
    assert step_limit([900]) == 600


def test_a_toy_set_from_parallel_workers_equals_inline_rollouts(tmp_path):
    out = tmp_path / "r3"
    assert main(["--task", "R3", "--episodes", "2", "--out", str(out), "--workers", "2", "--no-cameras",
                 "--seed", "5", "--pace", "0.8", "0.9", "--quiet", "--no-progress"]) == 0
    summary = json.loads((out / "demos.json").read_text())
    assert summary["seeds"] == [5, 6] and summary["failed"] == [] and summary["arm"] == "nova5"
    assert summary["pace"] == [0.8, 0.9]
    assert summary["step_limit"] == step_limit(summary["lengths"])
    dataset = Dataset(out)
    assert len(dataset) == 2 and all(e.success and e.task == "R3" for e in dataset.entries)
    episodes = load_episodes(out / "arrays")
    assert [e.length for e in episodes] == summary["lengths"]
    assert episodes[0].instruction == "press the button three times, then move the arm aside"
    inline = run_expert("R3", 6, RolloutConfig(pace=(0.8, 0.9)))  # the second worker's episode, run here
    np.testing.assert_allclose(episodes[1].executed, inline.executed, atol=1e-6)  # float32 in the arrays
    np.testing.assert_allclose(episodes[1].state, inline.state, atol=1e-6)
    np.testing.assert_allclose(episodes[1].objects, inline.objects, atol=1e-6)
    assert not np.allclose(episodes[0].executed[:100], episodes[1].executed[:100])  # seeds 5 and 6 differ
    log = dataset.episode(0)
    assert any("expert stage press3" in text for *_, text in log.events)
    assert any("task event arm:aside" in text for *_, text in log.events)
    # A rerun never overwrites a set.
    assert main(["--task", "R3", "--episodes", "1", "--out", str(out), "--quiet"]) == 2


def test_a_toy_set_with_cameras_holds_both_views(tmp_path):
    out = tmp_path / "t1"
    assert main(["--task", "T1", "--episodes", "1", "--out", str(out), "--workers", "1", "--image-size", "32x24",
                 "--quiet", "--no-progress"]) == 0
    (episode,) = load_episodes(out / "arrays")
    assert episode.images["head"].shape == (episode.length, 24, 32, 3)
    assert episode.images["wrist"].shape == (episode.length, 24, 32, 3)
    assert episode.images["wrist"].std() > 5  # real frames, not blank


def test_slower_operators_make_longer_demonstrations_of_the_same_reset():
    slow, brisk = (run_expert("R3", 0, RolloutConfig(pace=(p, p))) for p in (0.6, 1.2))
    assert slow.success and brisk.success
    assert slow.length > 1.35 * brisk.length  # moves take twice as long; grip, hold and pause times are physics


@pytest.mark.parametrize("args,message", [
    (["--task", "R33", "--out", "x"], "did you mean 'R3'"),
    (["--task", "R3", "--pace", "1.2", "0.9", "--out", "x"], "--pace: must be two speeds"),
    (["--task", "R3", "--episodes", "0", "--out", "x"], "--episodes"),
    (["--task", "R3", "--image-size", "big", "--out", "x"], "--image-size"),
])
def test_bad_arguments_name_the_field(args, message, tmp_path, capsys):
    args = [a if a != "x" else str(tmp_path / "x") for a in args]
    assert main(args) == 2
    assert message in capsys.readouterr().err


def test_help_runs_as_a_module():
    result = subprocess.run([sys.executable, "-m", "sim.demos", "--help"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and "--episodes" in result.stdout and "step limit" in result.stdout


def test_an_interrupted_run_leaves_nothing_that_blocks_the_next(tmp_path, monkeypatch):
    import sim.demos as demos

    out = tmp_path / "r3"
    (out / "staging").mkdir(parents=True)
    (out / "staging" / "seed_41.mcap").write_bytes(b"half a log from a killed run")  # stale: from an older run

    def interrupted(job):
        raise KeyboardInterrupt

    monkeypatch.setattr(demos, "record_demo", interrupted)
    with pytest.raises(KeyboardInterrupt):
        demos.generate(demos.build_parser().parse_args(["--task", "R3", "--episodes", "1", "--out", str(out),
                                                         "--workers", "1", "--no-cameras", "--no-progress"]))
    assert not (out / "staging").exists() and not (out / "demos.json").exists()
