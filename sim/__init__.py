"""The MuJoCo twin: robot + scene physics, rendering, tasks, and the emulators that expose it over real protocols."""

import os

# Headless rendering: choose EGL (Mesa's llvmpipe here) before anything imports mujoco, unless a display exists.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"
