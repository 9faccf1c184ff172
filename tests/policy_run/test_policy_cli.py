"""The policy flags of `python -m stack.run` and `python -m stack.evaluate`: results printed, bad input named."""

import re

import pytest

from stack.evaluate import main as evaluate_main
from stack.policy_setup import DEFAULT_CHECKPOINTS
from stack.run import main as run_main


def test_evaluate_prints_both_policies_rates_and_scores(toy_checkpoint, tmp_path, capsys):
    out = tmp_path / "outcomes.json"
    assert evaluate_main(["--checkpoint", str(toy_checkpoint()), "--episodes", "2", "--step-limit", "15",
                          "--no-progress", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "R3: 2 seeds (1000..1001) per policy, step limit B = 15 action steps" in text
    for name in ("ActMem", "base (memoryless)"):
        assert re.search(rf"^{re.escape(name)} +\d/2 \(\d+%\) +\d\.\d{{3}}  0:\d", text, re.M), text
    assert '"seed": 1001' in out.read_text() and '"step_limit": 15' in out.read_text()


def test_evaluate_base_only_and_the_step_limit_from_demos_json(toy_checkpoint, tmp_path, capsys):
    (tmp_path / "demos.json").write_text('{"task": "R3", "step_limit": 12}')
    assert evaluate_main(["--checkpoint", str(toy_checkpoint(plugin=False)), "--episodes", "1", "--base-only",
                          "--data", str(tmp_path), "--seed", "7", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "(7..7) per policy, step limit B = 12" in text and "base (memoryless)" in text and "ActMem" not in text
    (tmp_path / "arrays").mkdir()  # the set's arrays/ folder (what policies.train reads) finds the set's B too
    assert evaluate_main(["--checkpoint", str(toy_checkpoint(plugin=False)), "--episodes", "1", "--base-only",
                          "--data", str(tmp_path / "arrays"), "--seed", "7", "--quiet"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 1 and re.fullmatch(r"R3 seeds 7\.\.7: base \(memoryless\) [01]/1 score \d\.\d{3}", lines[0])


@pytest.mark.parametrize("command", [run_main, evaluate_main])
def test_a_missing_or_corrupt_checkpoint_is_a_clear_error(command, tmp_path, capsys):
    assert command(["--checkpoint", str(tmp_path / "nope.pt"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "policy.checkpoint" in err and "no such checkpoint file" in err and "policies.train" in err
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"\x80\x02 not a checkpoint at all" * 10)
    assert command(["--checkpoint", str(corrupt), "--quiet"]) == 2
    assert "not a readable policy checkpoint" in capsys.readouterr().err


@pytest.mark.parametrize("args, expected", [
    (["--robot", "nova", "--source", "policy"], "controller gives no object poses"),
    (["--source", "scripted", "--task", "R1"], "policy.task: the scripted motion runs no task"),
    (["--task", "R33"], "did you mean 'R3'"),
    (["--step-limit", "-1"], "policy.step_limit"),
])
def test_bad_policy_flags_name_the_problem(args, expected, capsys):
    assert run_main([*args, "--no-log"]) == 2
    assert expected in capsys.readouterr().err


def test_a_task_whose_checkpoint_is_not_in_this_checkout_is_refused(monkeypatch, capsys):
    monkeypatch.delitem(DEFAULT_CHECKPOINTS, "T5")  # a checkout that ships no T5 policy (every task has one today)
    assert run_main(["--task", "T5", "--no-log"]) == 2
    err = capsys.readouterr().err
    assert "no checkpoint ships for task 'T5'" in err and "--checkpoint" in err


def test_a_checkpoint_for_another_task_or_without_a_plug_in_is_refused(toy_checkpoint, tmp_path, capsys):
    other = toy_checkpoint("t1.pt", meta={"task": "T1", "step_limit": 20})
    assert run_main(["--checkpoint", str(other), "--no-log"]) == 2
    assert "trained on task 'T1', not 'R3'" in capsys.readouterr().err
    base = toy_checkpoint("base.pt", plugin=False)
    assert run_main(["--checkpoint", str(base), "--no-log"]) == 2
    err = capsys.readouterr().err
    assert "holds only a base" in err and "--base-only" in err
    path = tmp_path / "run.toml"
    path.write_text("[execution]\nhorizon = 16\nblock = 8\n")
    assert run_main(["--checkpoint", str(toy_checkpoint("h8.pt", horizon=8, exec_steps=4)), "--config", str(path),
                     "--no-log"]) == 2
    assert "execution.horizon: 16 differs from the policy checkpoint's 8" in capsys.readouterr().err


def test_a_checkpoint_from_another_arm_is_refused_naming_both(toy_checkpoint, capsys):
    nova5 = toy_checkpoint("nova5.pt", meta={"task": "R3", "arm": "nova5", "step_limit": 20})
    assert run_main(["--checkpoint", str(nova5), "--arm", "nova2", "--no-log", "--no-cameras"]) == 2
    err = capsys.readouterr().err
    assert "arm:" in err and "trained on nova5 demonstrations, not nova2" in err and "--arm nova5" in err
    assert run_main(["--checkpoint", str(nova5), "--arm", "nova5", "--no-log", "--no-cameras"]) == 0


def test_a_policy_that_refuses_the_task_is_a_stack_error(toy_checkpoint, capsys):
    short = toy_checkpoint("short.pt", max_text_tokens=8)  # the R3 instruction has 11 words and marks
    assert run_main(["--checkpoint", str(short), "--no-log", "--no-cameras"]) == 1
    err = capsys.readouterr().err
    assert "PolicySourceError: the policy cannot start the episode" in err and "max_text_tokens is 8" in err


def test_evaluate_help_lists_its_flags():
    from stack.evaluate import build_parser

    text = build_parser().format_help()
    for flag in ("--task", "--episodes", "--checkpoint", "--base-only", "--seed", "--step-limit", "--data", "--json"):
        assert flag in text
