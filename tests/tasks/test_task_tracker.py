"""The subgoal tracker's success rule, as properties over every task's sequences: exactly the right events in order
succeed; one repetition too many or too few, or anything after completion, fails; the score is the matched prefix."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim.tasks import TASK_NAMES, make_task
from sim.tasks.tracker import SubgoalTracker


def _tracker(name: str) -> SubgoalTracker:
    spec = make_task(name)
    return SubgoalTracker(spec.sequences, spec.watched)


def _feed(tracker: SubgoalTracker, events) -> SubgoalTracker:
    for i, event in enumerate(events):
        tracker.observe(event, float(i))
    return tracker


@pytest.mark.parametrize("name", TASK_NAMES)
def test_every_accepted_sequence_succeeds_with_full_score(name):
    for sequence in make_task(name).sequences:
        tracker = _feed(_tracker(name), sequence)
        assert tracker.done and tracker.score == 1.0 and tracker.violation is None


@pytest.mark.parametrize("name", TASK_NAMES)
@given(data=st.data())
def test_any_extra_watched_event_anywhere_fails(name, data):
    spec = make_task(name)
    sequence = list(data.draw(st.sampled_from(spec.sequences)))
    extra = data.draw(st.sampled_from(sorted(spec.watched)))
    at = data.draw(st.integers(0, len(sequence)))
    events = sequence[:at] + [extra] + sequence[at:]
    # One watched event more than an accepted sequence holds can never be a complete, clean match.
    tracker = _feed(_tracker(name), events)
    assert not tracker.done
    assert tracker.score <= 1.0


@pytest.mark.parametrize("name", TASK_NAMES)
@given(data=st.data())
def test_any_missing_subgoal_fails_and_scores_the_prefix(name, data):
    spec = make_task(name)
    sequence = list(data.draw(st.sampled_from(spec.sequences)))
    drop = data.draw(st.integers(0, len(sequence) - 1))
    tracker = _feed(_tracker(name), sequence[:drop] + sequence[drop + 1:])
    assert not tracker.done
    assert tracker.score >= drop / len(sequence)  # the part before the gap still counts


@pytest.mark.parametrize("name", ["R1", "R3", "R4", "T1", "T3", "T5", "T6"])
def test_one_cycle_too_many_or_too_few_fails(name):
    """The paper's rule: the right number of repetitions, then the terminal action; cycling on fails."""
    spec = make_task(name)
    sequence = spec.sequences[0]
    terminal = sequence[-1]
    cycle = ("press:button",) if name == "R3" else ("lift:bowl", "rest:bowl:plate")
    body = sequence[:-1]
    assert _feed(_tracker(name), body + (terminal,)).done
    too_many = _feed(_tracker(name), body + cycle + (terminal,))
    too_few = _feed(_tracker(name), body[: -len(cycle)] + (terminal,))
    cycling = _feed(_tracker(name), body + (terminal,) + cycle)  # done, then carries on: no longer done
    for tracker in (too_many, too_few, cycling):
        assert not tracker.done and tracker.violation is not None
    assert too_many.score == len(body) / len(sequence)
    assert too_few.score == (len(body) - len(cycle)) / len(sequence)


@given(st.lists(st.sampled_from(["lift:bowl", "rest:bowl:plate", "arm:rest", "rest:bowl:table", "noise"]),
                max_size=12))
def test_score_is_the_longest_matched_prefix_and_unwatched_events_are_ignored(events):
    tracker = _feed(_tracker("T3"), events)
    watched = [e for e in events if e in tracker.watched]
    target = make_task("T3").sequences[0]
    prefix = 0
    while prefix < min(len(watched), len(target)) and watched[prefix] == target[prefix]:
        prefix += 1
    assert tracker.matched == prefix
    assert tracker.done == (watched == list(target))
    assert [e for _, e in tracker.history] == watched


def test_swap_accepts_either_bowl_first_but_not_a_mix():
    tracker = _tracker("T7")
    _feed(tracker, ["rest:bowl_b:plate_empty", "rest:bowl_a:plate_b", "rest:bowl_b:plate_a", "arm:rest"])
    assert tracker.done
    mixed = _feed(_tracker("T7"), ["rest:bowl_a:plate_empty", "rest:bowl_a:plate_b"])
    assert mixed.violation is not None and mixed.matched == 1


def test_sequences_must_be_watched_and_equally_long():
    with pytest.raises(ValueError, match="not watched"):
        SubgoalTracker((("a", "b"),), frozenset({"a"}))
    with pytest.raises(ValueError, match="equally long"):
        SubgoalTracker((("a",), ("a", "b")), frozenset({"a", "b"}))
