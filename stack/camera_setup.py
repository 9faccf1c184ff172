"""The run's cameras beyond the twin's own: real cameras from `--camera NAME=SOURCE` (drivers/cameras) recorded
with each frame's capture time and every stale/dead event on /log, an image policy's observation from them on a
real arm (`CameraObservations`), and the rig calibration file (`--rig`) applied to the twin so it renders what the
rig sees (and logged with each frame)."""

from __future__ import annotations

import numpy as np

from drivers.cameras import CameraEvent, CameraSet, OpenCVCamera, parse_camera_options
from drivers.cameras.ticks import CameraFrames
from stack.core.errors import ConfigError
from stack.core.state import RobotState
from stack.core.world import WorldView

FIRST_FRAME_S = 5.0  # a camera that delivers nothing in this long at start-up fails the run before the arm moves


def real_cameras(sources: tuple[str, ...], servo_rate_hz: float, rate_hz: float, recorder=None,
                 expected: tuple[str, ...] = ()) -> tuple[CameraSet, CameraFrames]:
    """Open and start `sources` (NAME=SOURCE each); the observer records their frames at about `rate_hz`."""
    configs = parse_camera_options(sources)
    names = tuple(c.name for c in configs)
    unknown = [n for n in names if expected and n not in expected]
    if unknown:
        raise ConfigError("--camera", f"camera {unknown[0]!r} is not one of the rig's {list(expected)}",
                          f"name the cameras {list(expected)} (e.g. --camera head=0 --camera wrist=1)")
    cameras = CameraSet([OpenCVCamera(c) for c in configs])
    cameras.start(first_frame_s=FIRST_FRAME_S)

    def on_event(event: CameraEvent) -> None:
        if recorder is not None:
            recorder.log_event(event.stamp_ns, "warning" if event.health.value != "fresh" else "info",
                               event.describe(), source="cameras")

    sinks = (recorder.on_frames,) if recorder is not None else ()
    return cameras, LoggedCameraFrames(cameras, round(servo_rate_hz / rate_hz), sinks, on_event)


class LoggedCameraFrames(CameraFrames):
    """CameraFrames whose health events are taken from the CameraSet's own list: a policy's worker thread checks the
    cameras' health too (CameraSet.observe), and an event its check saw first must reach the log all the same."""

    def __init__(self, cameras: CameraSet, every_ticks: int, sinks=(), on_event=None):
        super().__init__(cameras, every_ticks, sinks)
        self.log_event, self._logged = on_event, 0

    def on_tick(self, record) -> None:
        super().on_tick(record)
        events = self.cameras.events
        while self._logged < len(events):
            if self.log_event is not None:
                self.log_event(events[self._logged])
            self._logged += 1


class CameraObservations:
    """ObserveFn of an image policy on a real arm: the newest frame of each of `names`, at the policy's view size.

    It runs on the policy's worker thread (ThreadedChunkFeed): while a camera is stale it waits up to `max_wait_s`
    for a fresh frame (CameraSet.observe_waiting); meanwhile the executor runs out of chunk and holds the arm, the
    supervisor's policy watchdog stops it, and then the CameraStale ends the episode naming the camera. Frames of
    another size than `size` (the image contract's W x H, as the twin renders them) are resized to it (area
    interpolation); the runner then resizes to the model's input, as on the twin.
    """

    def __init__(self, cameras: CameraSet, names: tuple[str, ...], size: tuple[int, int] | None,
                 max_wait_s: float):
        self.cameras, self.names, self.size, self.max_wait_s = cameras, names, size, max_wait_s
        self.resized = 0  # frames resized to the view size
        self.ages_s: list[float] = []  # capture-to-observation age of the oldest frame, per observation

    def __call__(self, state: RobotState) -> WorldView:
        view = self.cameras.observe_waiting(state, self.max_wait_s)
        self.ages_s.append(max(self.cameras.last_ages_s[n] for n in self.names))
        return WorldView(images={name: self._fit(view.images[name]) for name in self.names})

    def _fit(self, image: np.ndarray) -> np.ndarray:
        if self.size is None or (image.shape[1], image.shape[0]) == tuple(self.size):
            return image
        import cv2

        self.resized += 1
        return cv2.resize(image, tuple(self.size), interpolation=cv2.INTER_AREA)


def check_frame_sizes(cameras: CameraSet, names: tuple[str, ...], size: tuple[int, int] | None) -> None:
    """Refuse cameras whose frames have another aspect ratio than the policy's view (resizing would distort what
    its demonstrations saw); called once the cameras have delivered, before the arm is connected."""
    if size is None:
        return
    width, height = size
    for name, frame in cameras.frames().items():
        h, w = frame.image.shape[:2]
        if name in names and abs(w / h - width / height) > 0.01 * width / height:
            raise ConfigError("--camera", f"camera {name} delivers {w}x{h} frames; the policy's image contract is "
                              f"{width}x{height}, another aspect ratio (resizing would distort its view)",
                              f"serve the camera at {width}x{height} or that aspect ratio (the emulator: "
                              f"--cameras-size {width}x{height})")


def apply_rig_to_twin(twin, rig_path: str) -> None:
    from sim.rig_cameras import apply_rig
    from stack.description.rig import load_rig

    apply_rig(twin.model, twin.data, load_rig(rig_path))
