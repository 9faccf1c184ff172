"""The subgoal tracker: matches the stream of events against the task's subgoal sequence(s), strictly.

A task watches a set of events. Each watched event must be the next subgoal of some accepted sequence; anything
else — a repetition too many, the terminal action too early, anything after the task was complete — is a violation,
and the episode can no longer succeed. This is the paper's success rule for R1..R4 ("the right number of repetitions,
then the terminal action"; endless cycling fails). Unwatched events (a bowl resting on the table, say) are ignored.

Several sequences may be accepted (swapping two bowls can start with either bowl); the tracker keeps the ones
consistent with what happened so far. The tiered score is the longest matched prefix over the sequence length.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class SubgoalTracker:
    sequences: tuple[tuple[str, ...], ...]
    watched: frozenset[str]
    matched: int = 0
    violation: str | None = None  # the first event that broke the sequence, with when it happened
    history: list[tuple[float, str]] = field(default_factory=list)  # every watched event seen, with its time
    _alive: list[tuple[str, ...]] = field(default_factory=list)

    def __post_init__(self):
        if not self.sequences or any(not s for s in self.sequences):
            raise ValueError("a task needs at least one non-empty subgoal sequence")
        lengths = {len(s) for s in self.sequences}
        if len(lengths) != 1:
            raise ValueError(f"accepted sequences must be equally long, got lengths {sorted(lengths)}")
        unwatched = {e for s in self.sequences for e in s} - self.watched
        if unwatched:
            raise ValueError(f"subgoals {sorted(unwatched)} are not watched events")
        self._alive = list(self.sequences)

    @property
    def total(self) -> int:
        return len(self.sequences[0])

    @property
    def done(self) -> bool:
        """Every subgoal met, in order, with nothing extra: success if it still holds at the final step."""
        return self.violation is None and self.matched == self.total

    @property
    def score(self) -> float:
        """Tiered score: subgoals satisfied (before any violation) / total."""
        return self.matched / self.total

    @property
    def next_subgoal(self) -> str | None:
        if self.violation is not None or self.matched == self.total:
            return None
        return self._alive[0][self.matched]

    def observe(self, event: str, t: float = 0.0) -> None:
        if event not in self.watched:
            return
        self.history.append((t, event))
        if self.violation is not None:
            return
        alive = [s for s in self._alive if self.matched < len(s) and s[self.matched] == event]
        if not alive:
            expected = self.next_subgoal or "nothing more (the task was complete)"
            self.violation = f"{event} at {t:.2f} s, expected {expected}"
            return
        self._alive = alive
        self.matched += 1
