"""Instruction tokens without a vocabulary file: hashed words.

Lower-cased words and punctuation marks, each mapped by CRC-32 to one of TEXT_VOCAB - 1 ids (0 is padding).
Deterministic, nothing to download, and ~5x fewer tokens than bytes (the prefix's cost grows with its length).
A lab's handful of instructions practically never collide; a real VLM's tokenizer replaces this in an adapter.
"""

from __future__ import annotations

import re
import zlib

import numpy as np

from policies.errors import ObservationError

TEXT_VOCAB = 4096
_WORD = re.compile(r"[^\W_]+|[^\w\s]", re.UNICODE)


def words(text: str) -> list[str]:
    return _WORD.findall(text.lower())


def tokenize(text: str, max_tokens: int) -> tuple[np.ndarray, np.ndarray]:
    """(ids (max_tokens,) int64, mask (max_tokens,) bool); refuses an instruction longer than max_tokens."""
    parts = words(text)
    if len(parts) > max_tokens:
        raise ObservationError(
            f"instruction has {len(parts)} words/marks but BaseConfig.max_text_tokens is {max_tokens}: "
            "shorten the instruction or train a base with a larger max_text_tokens"
        )
    ids = np.zeros(max_tokens, dtype=np.int64)
    ids[: len(parts)] = [1 + zlib.crc32(w.encode("utf-8")) % (TEXT_VOCAB - 1) for w in parts]
    return ids, ids > 0
