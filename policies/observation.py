"""The observation the policy consumes: one frozen, validated record per query.

Images are optional (empty in low-dimensional mode); which fields a model needs is checked by the input transform,
against its configuration. Arrays are validated, not converted, so a caller's dtype slip is caught at the edge.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from policies.config import CAMERAS, STATE_DIM
from policies.errors import ObservationError


@dataclass(frozen=True, eq=False, kw_only=True)
class Observation:
    """What the robot sees at a query: camera images, the robot state, the instruction, optional object poses.

    Keyword-only (Observation(images=..., state=..., instruction=..., objects=...)), so no field is swapped.

    images: {"head" | "wrist": uint8 (H, W, 3)}, may be empty in low-dim mode.
    state: float32 (7,): 6 joint positions (rad) + gripper opening in [0, 1].
    instruction: the task in words.
    objects: float32 (k,) flat object poses for the low-dim mode, or None.
    """

    images: dict[str, np.ndarray] = field(default_factory=dict)
    state: np.ndarray
    instruction: str
    objects: np.ndarray | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.images, dict):
            raise ObservationError(
                f"Observation.images must be a dict {{camera: uint8 HxWx3}}, got {type(self.images).__name__}"
            )
        for name, image in self.images.items():
            if name not in CAMERAS:
                raise ObservationError(f"Observation.images has camera {name!r}; cameras are {CAMERAS}")
            if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
                got = f"{image.dtype} {image.shape}" if isinstance(image, np.ndarray) else type(image).__name__
                raise ObservationError(
                    f"Observation.images[{name!r}] must be a uint8 array of shape (H, W, 3), got {got}; "
                    "fix: pass RGB frames as np.uint8 (for example np.clip(img * 255, 0, 255).astype(np.uint8))"
                )
        _check_vector("state", self.state, STATE_DIM)
        if not isinstance(self.instruction, str):
            raise ObservationError(f"Observation.instruction must be a str, got {type(self.instruction).__name__}")
        if self.objects is not None:
            _check_vector("objects", self.objects, None)


def _check_vector(name: str, value: object, length: int | None) -> None:
    want = f"({length},)" if length is not None else "(k,)"
    if not isinstance(value, np.ndarray) or value.dtype != np.float32 or value.ndim != 1:
        got = f"{value.dtype} {value.shape}" if isinstance(value, np.ndarray) else type(value).__name__
        raise ObservationError(
            f"Observation.{name} must be a float32 array of shape {want}, got {got}; "
            f"fix: np.asarray({name}, dtype=np.float32).reshape(-1)"
        )
    if length is not None and value.shape[0] != length:
        raise ObservationError(f"Observation.{name} must have shape {want}, got {value.shape}")
    if not np.all(np.isfinite(value)):
        raise ObservationError(f"Observation.{name} contains NaN or inf: {value}")
