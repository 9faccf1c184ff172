"""The protocol (stack/evaluation/): Wilson intervals, the plan's seeds, lockstep episodes equal to one-at-a-time
ones with one batched policy call per round, the command end to end (worker processes, resume, tables, figures,
the JSON contract, the math kernels each table ran on) and the refusal of a task without a trained checkpoint."""

import json

import numpy as np
import pytest

from stack.evaluate import main as evaluate_main
from stack.evaluation.lockstep import run_lockstep
from stack.core.errors import SafetyStop
from stack.evaluation.protocol import Job, ProtocolConfig, math_kernels, plan, record, run_config, shards
from stack.evaluation.tables import markdown, summarize, wilson
from stack.policy_setup import load_policy
from stack.run import run_episode
from tests.realtime.helpers import toy_checkpoint

LIMIT = 30  # action steps: 3 queries of the toy (s = 10)


def test_wilson_interval_matches_the_closed_form():
    low, high = wilson(10, 20)
    assert low == pytest.approx(0.2993, abs=1e-4) and high == pytest.approx(0.7007, abs=1e-4)
    low, high = wilson(0, 20)
    assert low == 0.0 and high == pytest.approx(0.1611, abs=1e-4)  # sound at 0 %, where the normal one collapses
    assert wilson(20, 20)[1] == 1.0 and wilson(19, 20)[0] < 0.95 < wilson(19, 20)[1]
    assert wilson(50, 100)[1] - wilson(50, 100)[0] < wilson(10, 20)[1] - wilson(10, 20)[0]  # more trials: narrower


def test_the_plan_gives_every_method_the_same_seeds(tmp_path):
    ck = toy_checkpoint(tmp_path)
    config = ProtocolConfig(tasks=("R3",), variants=("actmem", "base"), eval_seeds=2, trials=3, seed=50,
                            checkpoint=ck, out=tmp_path)
    jobs = plan(config)
    assert len(jobs) == 2 * 2 * 3
    seeds = {v: [j.seed for j in jobs if j.variant == v] for v in ("actmem", "base")}
    assert seeds["actmem"] == seeds["base"] == [50, 51, 52, 1050, 1051, 1052]
    assert len({j.key for j in jobs}) == len(jobs)
    groups = shards(jobs, 4)
    assert sorted(len(s.jobs) for s in groups) == [2, 2, 4, 4]
    assert all(len({(j.variant, j.train_seed) for j in s.jobs}) == 1 for s in groups)  # one policy per shard
    assert {s.base_only for s in groups} == {True, False}


def test_a_batched_query_gives_each_episode_its_own_chunk(tmp_path):
    """Three episodes, three observations and seeds, one batched call: each chunk is the one it gets alone."""
    import threading

    from policies import Observation
    from stack.description import arm_spec
    from stack.evaluation.lockstep import LockstepBatcher
    from tests.realtime.helpers import R3_INSTRUCTION

    ck = toy_checkpoint(tmp_path, spread=0.05)
    home = np.append(arm_spec("nova5").home, 1.0).astype(np.float32)
    obs = [Observation(images={}, state=home + 0.01 * k, instruction=R3_INSTRUCTION,
                       objects=np.full(7, 0.1 * k, np.float32)) for k in range(3)]
    alone = []
    for k in range(3):
        runner = load_policy(ck, "R3").runner
        runner.reset(R3_INSTRUCTION, 1000 + k)
        alone.append(runner.act(obs[k]))
    batcher = LockstepBatcher(load_policy(ck, "R3").runner)
    slots = [batcher.runner() for _ in range(3)]
    got = [None] * 3

    def ask(k):
        slots[k].reset(R3_INSTRUCTION, 1000 + k)
        got[k] = slots[k].act(obs[k])

    threads = [threading.Thread(target=ask, args=(k,)) for k in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert batcher.rounds == 1 and batcher.queries == 3
    for k in range(3):
        np.testing.assert_allclose(got[k], alone[k], atol=1e-6)
    assert np.abs(got[0] - got[1]).max() > 1e-3


def _executed(result):
    return np.concatenate([block[mask] for block, mask in result.source.fed])


@pytest.mark.parametrize("base_only", [False, True])
def test_lockstep_episodes_equal_one_at_a_time_with_one_batched_call_per_round(tmp_path, base_only):
    ck = toy_checkpoint(tmp_path, step_limit=LIMIT)
    policy = load_policy(ck, "R3", base_only=base_only)
    jobs = [Job("R3", "base" if base_only else "actmem", 0, 0, k, 1000 + k, str(ck), 0, "nova5") for k in range(3)]
    configs = [run_config(j, policy, base_only) for j in jobs]
    alone = [run_episode(c, load_policy(ck, "R3", base_only=base_only)) for c in configs]
    together = run_lockstep(policy, [lambda p, c=c: run_episode(c, p) for c in configs])
    rounds, queries = run_lockstep.last_rounds
    assert queries == sum(r.source.chunks for r in alone) == 3 * 3 and rounds == 3  # all three asked each round
    for a, b in zip(alone, together):
        # The same actions up to the batched kernels' rounding (a batch of one is bit-identical, below).
        np.testing.assert_allclose(_executed(b), _executed(a), atol=1e-5)
        assert b.task == a.task
    assert not np.allclose(_executed(together[0]), _executed(together[1]), atol=1e-3)  # per-episode noise and scene
    single = run_lockstep(policy, [lambda p: run_episode(configs[0], p)])[0]
    np.testing.assert_array_equal(_executed(single), _executed(alone[0]))


def test_the_command_runs_resumes_and_writes_the_tables(tmp_path, capsys):
    ck = toy_checkpoint(tmp_path, step_limit=LIMIT)
    out, js = tmp_path / "eval", tmp_path / "episodes.json"
    args = ["--task", "R3", "--checkpoint", str(ck), "--variants", "actmem", "base", "--eval-seeds", "2",
            "--trials", "2", "--workers", "2", "--lockstep", "2", "--out", str(out), "--json", str(js),
            "--no-progress"]
    assert evaluate_main(args) == 0
    text = capsys.readouterr().out
    assert "### R3 (B = 30 action steps)" in text and "8 episodes run" in text and "0 already done" in text
    lines = (out / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == 8
    rows = json.loads(js.read_text())
    assert set(rows) == {"ActMem", "base (memoryless)"}
    for r in rows["ActMem"]:
        assert {"task", "seed", "policy", "success", "score"} <= set(r) and r["task"] == "R3"
    assert sorted(r["seed"] for r in rows["ActMem"]) == [1000, 1001, 2000, 2001]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["R3"]["variants"]["actmem"]["episodes"] == 4
    assert summary["R3"]["variants"]["base"]["kernels"] == [math_kernels()]  # the workers' kernels, recorded
    assert (out / "summary.md").read_text().startswith("### R3") and (out / "success_R.png").stat().st_size > 1000
    assert evaluate_main(args) == 0  # a rerun: nothing left to do
    again = capsys.readouterr().out
    assert "0 episodes run" in again and "8 already done" in again
    assert (out / "episodes.jsonl").read_text().splitlines() == lines
    assert evaluate_main(args[:10] + ["3"] + args[11:]) == 0  # one more trial per eval seed: only those run
    assert "4 episodes run (" in capsys.readouterr().out
    assert len((out / "episodes.jsonl").read_text().splitlines()) == 12
    assert evaluate_main(args[:6] + args[7:]) == 0  # one variant: its table, and a word on the other
    assert "episodes.jsonl also holds base on R3: not in these tables" in capsys.readouterr().out
    assert set(json.loads((out / "summary.json").read_text())["R3"]["variants"]) == {"actmem"}


def test_a_task_without_a_trained_checkpoint_is_refused_naming_what_to_train(tmp_path, capsys):
    # every task ships an ActMem checkpoint; no task ships its ablations
    assert evaluate_main(["--task", "R3", "T5", "--variants", "actmem", "no-pae", "--trials", "1", "--out",
                          str(tmp_path), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "no trained checkpoint for task R3, variant no-pae, train seed 0" in err
    assert "python -m sim.demos --task R3" in err and "--ablation no_pae" in err and "--checkpoint-dir" in err
    assert not (tmp_path / "episodes.jsonl").exists()  # refused before anything ran
    assert evaluate_main(["--task", "R3", "--train-seeds", "2", "--out", str(tmp_path), "--no-progress"]) == 2
    assert "train seed 1" in capsys.readouterr().err


def test_a_failed_episode_is_a_record_not_a_crash():
    job = Job("R3", "actmem", 0, 0, 0, 7, "x.pt", 0, "nova5")
    r = record(job, SafetyStop("the arm was stopped"), 0.1)
    assert r["success"] is False and "SafetyStop" in r["error"] and r["policy"] == "ActMem"
    assert r["stopped_by"] == "SafetyStop"
    assert summarize([r])["R3"]["variants"]["actmem"]["errors"] == 1


def test_a_table_says_how_the_failed_episodes_ended():
    from stack.policy_episode import TaskOutcome

    def outcome(seed, matched, violation=None, safety="normal"):
        return TaskOutcome("T3", seed, "ActMem", matched == 4 and violation is None, matched / 4, matched, 4,
                           violation, safety, (), 320)

    ends = [outcome(1, 4), outcome(2, 0), outcome(3, 0), outcome(4, 2), outcome(5, 1, "rest:bowl at 3 s"),
            outcome(6, 3, safety="protective_stop"), SafetyStop("tick 9: estop: collision")]
    records = [record(Job("T3", "actmem", 0, 0, k, 900 + k, "x.pt", 0, "nova5"), end, 0.1)
               for k, end in enumerate(ends)]
    records.append({**records[-1], "key": "written before stopped_by", "stopped_by": None})  # read from its error
    row = summarize(records)["T3"]["variants"]["actmem"]
    assert row["successes"] == 1 and sum(row["failures"].values()) == 7
    assert row["failures"] == {"out of steps (no subgoal met)": 2, "SafetyStop": 2, "out of steps": 1,
                               "out of order": 1, "safety protective_stop": 1}
    text = markdown(summarize(records))
    assert "| 2 out of steps (no subgoal met), 2 SafetyStop, 1 out of steps, 1 out of order, 1 safety protective_stop" \
        in text


def test_a_table_says_which_math_kernels_ran_it_and_warns_when_they_differ():
    import torch

    job = Job("R3", "actmem", 0, 0, 0, 7, "x.pt", 0, "nova5")
    here = record(job, SafetyStop("stop"), 0.1)
    assert here["kernels"].endswith(torch.backends.cpu.get_cpu_capability())
    assert f"Math kernels: {here['kernels']}." in markdown(summarize([here]))
    elsewhere = here | {"variant": "base", "kernels": "torch 0.0 (another machine), AVX2"}
    text = markdown(summarize([here, elsewhere]))
    assert "Mixed math kernels" in text and "another machine" in text and "ATEN_CPU_CAPABILITY" in text


def test_each_episode_is_on_disk_as_it_ends_even_if_its_shard_then_crashes(tmp_path, monkeypatch):
    import stack.run
    from stack.evaluation.protocol import ResultStore, Shard, run_shard

    ck = toy_checkpoint(tmp_path, step_limit=20)
    real = stack.run.run_episode

    def flaky(config, policy=None, live=None):
        if config.seed == 1001:
            raise RuntimeError("worker died")  # not a StackError: the shard itself fails
        return real(config, policy)

    monkeypatch.setattr(stack.run, "run_episode", flaky)
    store = ResultStore(tmp_path / "out")
    jobs = tuple(Job("R3", "actmem", 0, 0, k, 1000 + k, str(ck), 0, "nova5") for k in range(2))
    with pytest.raises(RuntimeError, match="worker died"):
        run_shard(Shard(jobs, False, sink=str(store.path)))
    assert [r["seed"] for r in store.records()] == [1000]  # the finished episode was kept; a rerun runs only 1001
    assert store.done() == {jobs[0].key}
