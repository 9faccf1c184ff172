"""Headless rendering of the twin's cameras, batched: every camera into one framebuffer, one read-back per frame.

With Mesa's software EGL the read-back is a large near-fixed cost per call, so rendering the head and wrist cameras
side by side into one buffer and reading it once is faster than one Renderer per camera (benchmarks/bench_twin.py).
Not thread-safe: the GL context belongs to the thread that created the rig.
"""

from __future__ import annotations

import mujoco
import numpy as np


class CameraRig:
    def __init__(self, model: mujoco.MjModel, cameras: tuple[str, ...], width: int = 160, height: int = 120):
        if width <= 0 or height <= 0:
            raise ValueError(f"camera size must be positive, got {width}x{height}")
        self.model, self.cameras, self.width, self.height = model, cameras, width, height
        self._camera_ids = []
        for name in cameras:
            index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
            if index < 0:
                valid = [model.camera(i).name for i in range(model.ncam)]
                raise ValueError(f"camera {name!r} not in the model; cameras are {valid}")
            self._camera_ids.append(index)
        total_width = width * len(cameras)
        if total_width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            model.vis.global_.offwidth = max(model.vis.global_.offwidth, total_width)
            model.vis.global_.offheight = max(model.vis.global_.offheight, height)
        self._gl = mujoco.GLContext(total_width, height)
        self._gl.make_current()
        self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._scene = mujoco.MjvScene(model, maxgeom=4000)
        self._option = mujoco.MjvOption()
        self._perturb = mujoco.MjvPerturb()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._buffer = np.zeros((height, total_width, 3), dtype=np.uint8)
        self._rects = [mujoco.MjrRect(i * width, 0, width, height) for i in range(len(cameras))]
        self._full = mujoco.MjrRect(0, 0, total_width, height)

    def render(self, data: mujoco.MjData) -> dict[str, np.ndarray]:
        """All cameras at the current state: {name: (height, width, 3) uint8}, freshly allocated per call."""
        self._gl.make_current()
        for camera_id, rect in zip(self._camera_ids, self._rects):
            self._camera.fixedcamid = camera_id
            mujoco.mjv_updateScene(self.model, data, self._option, self._perturb, self._camera,
                                   mujoco.mjtCatBit.mjCAT_ALL, self._scene)
            mujoco.mjr_render(rect, self._scene, self._context)
        mujoco.mjr_readPixels(self._buffer, None, self._full, self._context)
        frame = self._buffer[::-1]  # OpenGL's origin is bottom-left
        return {name: frame[:, i * self.width:(i + 1) * self.width].copy() for i, name in enumerate(self.cameras)}

    def close(self) -> None:
        if self._gl is not None:
            self._context.free()
            self._gl.free()
            self._gl = None

    def __enter__(self) -> "CameraRig":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
