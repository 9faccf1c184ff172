"""Exceptions of the policies package: one root, a few meaningful kinds.

The package must not import stack/ (DESIGN.md: policies are hardware-agnostic), so it has its own root,
`PolicyError`; the stack can catch it beside its own errors.
"""


class PolicyError(Exception):
    """Root of every error the policies package raises on purpose."""


class PolicyConfigError(PolicyError, ValueError):
    """A configuration value is out of range; the message names the field and the valid range."""


class ObservationError(PolicyError, ValueError):
    """An observation (or an executed block) has the wrong shape, dtype or content; the message says the fix."""


class ProtocolError(PolicyError, RuntimeError):
    """The runner's call order was broken (for example act() twice without feed_executed())."""


class CheckpointError(PolicyError, ValueError):
    """A checkpoint file is missing, of another format, or inconsistent with its configuration."""


class DataError(PolicyError, ValueError):
    """A training episode file does not follow the documented format (policies/data.py)."""
