"""Adapters that feed the recorder from the parts that produce what it logs, without logs importing those parts."""

from __future__ import annotations

import numpy as np

from logs.recorder import Recorder


class RecordedChunkSource:
    """Wraps a chunk source (stack.execution's ChunkSource: next_chunk, feed_executed) and records every chunk it
    produces (`/action/chunk`), stamped with the observation it answers. Safe from a policy thread: the recorder
    only enqueues."""

    def __init__(self, source, recorder: Recorder, action_rate_hz: float):
        self.source, self.recorder, self.action_rate_hz = source, recorder, action_rate_hz

    def next_chunk(self, state, t: float) -> np.ndarray | None:
        chunk = self.source.next_chunk(state, t)
        if chunk is not None:
            self.recorder.record_chunk(state.stamp_ns, chunk, round(t * self.action_rate_hz))
        return chunk

    def feed_executed(self, block: np.ndarray, mask: np.ndarray) -> None:
        self.source.feed_executed(block, mask)

    def __getattr__(self, name):  # anything else (stats, close) is the wrapped source's
        return getattr(self.source, name)
