"""An emulated DOBOT Nova controller: the MuJoCo twin behind the real V4 dashboard and 30004 feedback protocol.

Use it in-process (`NovaController(ControllerConfig(dashboard_port=0, feedback_port=0)).start()`, then read the
chosen ports) or as its own process: `python -m sim.nova_controller --help`.
"""

import sim  # noqa: F401  (headless rendering set-up before mujoco loads)
from sim.nova_controller.controller import ControllerConfig, NovaController

__all__ = ["ControllerConfig", "NovaController"]
