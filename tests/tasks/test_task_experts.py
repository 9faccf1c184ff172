"""The scripted experts on the real path (ChunkExecutor -> SafetySupervisor -> TwinDriver -> MuJoCo): they solve their
tasks from seeded resets, what they record is what the executed-action tap feeds back, the task judges reject a
physical rollout with one repetition too many or too few, and the repeated stages really are aliased.

Full rollouts here: every expert (R1, R2 and R3 with cameras, R4, T3, T5, T6, T7), three wrong R3 scripts and one
wrong T1 script; T1's expert records a demonstration in test_task_demos.py. `python benchmarks/bench_tasks.py` runs
every expert on several seeds (docs/tasks.md has the figures).
"""

import numpy as np
import pytest

from sim.experts.rollout import RolloutConfig, run_expert
from sim.experts.scripts import bowl_cycles, button_presses
from sim.tasks import make_task
from stack.description import arm_spec
from stack.kinematics.model import ArmModel

FK = ArmModel(arm_spec("nova5"))


def _tcp(action: np.ndarray) -> np.ndarray:
    return FK.transform(action[:6], "tcp")[:3, 3]


SMALL_CAMERAS = RolloutConfig(cameras=True, image_width=48, image_height=36)


@pytest.fixture(scope="module")
def r3():
    return run_expert("R3", 0, SMALL_CAMERAS)


@pytest.fixture(scope="module")
def r2():
    return run_expert("R2", 2, SMALL_CAMERAS)


def _assert_solved(rollout):
    assert rollout.success, f"{rollout.task} seed {rollout.seed}: {rollout.violation}; events {rollout.events}"
    assert rollout.score == 1.0
    assert not [e for e in rollout.safety_events if "stop" in e], rollout.safety_events
    assert np.all(rollout.valid)
    watched = [e for _, e in rollout.events if e in make_task(rollout.task).watched]
    assert tuple(watched) in make_task(rollout.task).sequences


def test_the_r3_expert_presses_three_times_then_moves_aside(r3):
    _assert_solved(r3)
    assert [m for _, m in r3.marks] == ["to_button", "press1", "press2", "press3", "aside"]
    assert r3.images["head"].shape == (r3.length, 36, 48, 3) and r3.images["wrist"].shape == (r3.length, 36, 48, 3)


# T1: test_task_demos.py records one; R2 and R3 have tests of their own below.
@pytest.mark.parametrize("task,seed", [("R1", 1), ("R4", 2), ("T3", 3), ("T5", 5), ("T6", 6), ("T7", 4)])
def test_experts_solve_their_tasks_from_seeded_resets(task, seed):
    _assert_solved(run_expert(task, seed))


def test_the_r2_expert_weighs_the_mango_then_puts_it_in_the_basket(r2):
    _assert_solved(r2)


def test_what_is_recorded_is_what_the_tap_fed_back(r3):
    """The demo's executed action per step is the approved target the executed-action tap delivered in blocks."""
    fed = np.concatenate([block[mask] for block, mask in r3.fed])
    assert len(fed) > 0.8 * r3.length  # all but the last, never requested, block
    np.testing.assert_array_equal(fed, r3.executed[: len(fed)])


def test_reruns_with_one_seed_are_identical_with_or_without_cameras(r3):
    again = run_expert("R3", 0)  # no rendering this time: rendering must not touch the physics
    np.testing.assert_array_equal(again.executed, r3.executed)
    np.testing.assert_array_equal(again.objects, r3.objects)  # (other seeds reset differently: test_task_scenes)


@pytest.mark.parametrize("presses,aside,why", [
    (2, True, "arm:aside"),  # one press too few, then the terminal action: rejected when the arm goes aside
    (4, True, "press:button"),  # one press too many: rejected at the fourth press
    (3, False, None),  # the right presses but no terminal action: incomplete
])
def test_the_judge_rejects_a_physical_rollout_with_the_wrong_number_of_presses(presses, aside, why):
    rollout = run_expert("R3", 0, script=button_presses(presses, aside))
    presses_seen = [e for _, e in rollout.events].count("press:button")
    assert presses_seen == presses  # the physics did what the script did
    assert not rollout.success
    if why is None:
        assert rollout.violation is None and rollout.score == 0.75  # 3 of 4 subgoals, nothing wrong, not done
    else:
        assert why in rollout.violation


def test_one_bowl_cycle_too_many_fails_t1():
    rollout = run_expert("T1", 3, script=bowl_cycles(2, "rest"))
    assert [e for _, e in rollout.events].count("rest:bowl:plate") == 2
    assert not rollout.success and "lift:bowl" in rollout.violation
    assert rollout.score == 2 / 3


def _observation(rollout, step):
    return rollout.state[step], {cam: frames[step].astype(float) for cam, frames in rollout.images.items()}


def _distance(a, b):
    (state_a, images_a), (state_b, images_b) = a, b
    return (float(np.abs(state_a - state_b).max()),
            max(float(np.abs(images_a[c] - images_b[c]).mean()) for c in images_a))


@pytest.mark.parametrize("which", ["R3", "R2"])
def test_matching_stages_look_the_same_but_need_different_actions(which, r3, r2):
    """R3: above the button after the 2nd press and after the 3rd; the expert presses again after the 2nd, moves
    aside after the 3rd. R2: holding the mango above the scale before weighing and after picking it up again; the
    expert lowers it onto the scale the first time, carries it to the basket the second. Same state and images,
    different next actions."""
    rollout, first, second = (r3, "press3", "aside") if which == "R3" else (r2, "weigh", "to_basket")
    marks = {name: step for step, name in rollout.marks}
    a, b = marks[first], marks[second]  # both: at rest at the repeated pose, the next move about to start
    state_gap, image_gap = _distance(_observation(rollout, a), _observation(rollout, b))
    assert state_gap < 2e-3  # rad / opening
    assert image_gap < 1.0  # mean absolute difference in 0..255 levels, worst of the two cameras
    # The tolerance means something: a few steps into the first stage's next move, the same comparison is far larger.
    moving_state, moving_image = _distance(_observation(rollout, a), _observation(rollout, a + 8))
    assert moving_state > 10 * state_gap and moving_image > 2 * image_gap
    # ... and what comes next differs: straight down (press, set down), or sideways (aside, to the basket).
    ahead = 12
    down = _tcp(rollout.executed[a + ahead]) - _tcp(rollout.executed[a])
    away = _tcp(rollout.executed[b + ahead]) - _tcp(rollout.executed[b])
    assert down[2] < -0.01 and np.linalg.norm(down[:2]) < 0.005
    assert np.linalg.norm(away[:2]) > 0.03
