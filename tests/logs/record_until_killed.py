"""Child process of the crash test: records a real-time twin episode with cameras until it is killed.

Run as `python record_until_killed.py OUT.mcap`; prints one line once the first ticks are queued.
"""

import sys
import time

import numpy as np

from logs.metadata import EpisodeInfo
from logs.recorder import Recorder
from safety.supervisor import SafetySupervisor
from sim.cameras import TwinCameras
from sim.render import CameraRig
from sim.twin import Twin
from sim.twin_driver import TwinDriver
from stack.clock import WallClock
from stack.description import arm_spec
from stack.loop import ControlLoop
from stack.proposal import Proposal


class RealTimeTwinClock(WallClock):
    """Paced by the wall clock, as on hardware; the twin's physics follows."""

    def __init__(self, twin):
        super().__init__()
        self.twin, self._sim0 = twin, twin.time

    def sleep_until(self, t_ns):
        super().sleep_until(t_ns)
        self.twin.step_to(self._sim0 + t_ns / 1e9)


class Endless:
    def __init__(self, arm):
        self.arm = arm

    def next_target(self, state, tick, t):
        if tick == 10:
            print("recording", flush=True)
        return Proposal(np.append(self.arm.home + 0.2 * np.sin(t) * np.ones(6), 1.0))


def main(path):
    arm = arm_spec("nova5")
    twin = Twin(arm)
    driver = TwinDriver(twin)
    driver.connect()
    driver.enable()
    supervisor = SafetySupervisor(arm, driver, 1 / 125)
    supervisor.start(driver.read_state())
    recorder = Recorder(path, arm, EpisodeInfo("sim", "nova5", 125.0, task="endless", cameras=arm.cameras),
                        safety=supervisor).start()
    rig = CameraRig(twin.model, arm.cameras, 160, 120)
    cameras = TwinCameras(twin, rig, 12, sinks=(recorder.on_frames,))
    loop = ControlLoop(driver, supervisor, Endless(arm), RealTimeTwinClock(twin), 125.0, (cameras, recorder))
    loop.run(max_ticks=10**9)
    time.sleep(1e9)


if __name__ == "__main__":
    main(sys.argv[1])
