"""Offscreen MuJoCo rendering of any backend's state.

Videos are always drawn by MuJoCo (PyBullet's DIRECT renderer draws no height
fields): the scene is compiled once for drawing, and each frame copies a
:class:`BatchState` (one environment) into it. Set MUJOCO_GL=egl (or osmesa)
on a machine without a screen.
"""
from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from skatesim.backends.servo import BatchState# noqa: E402
from skatesim.backends.mujoco_compile import compile_scene, place_terrain  # noqa: E402
from skatesim.description import Scene  # noqa: E402


def pose_into(compiled, data: mujoco.MjData, state: BatchState, env: int = 0) -> None:
    """Put environment ``env``'s pose of ``state`` into ``data`` and run mj_forward."""
    data.qpos[:3] = state.base_pos[env]
    data.qpos[3:7] = state.base_quat[env]
    data.qpos[compiled.qpos_index] = state.joint_pos[env]
    mujoco.mj_forward(compiled.model, data)


class SceneRenderer:
    """Draws one environment of a :class:`BatchState` with MuJoCo's offscreen renderer."""

    def __init__(self, scene: Scene, width: int = 640, height: int = 480):
        self.compiled = compile_scene(scene)
        self.model = self.compiled.model
        self.data = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, height=height, width=width)
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.distance = 4.0
        self.camera.azimuth = 135.0
        self.camera.elevation = -22.0
        self._terrain = (None, None)

    def _set_terrain(self, shift, amplitude_scale):
        c, m = self.compiled, self.model
        key = (tuple(np.round(shift, 9)), round(float(amplitude_scale), 9))
        if key == self._terrain:
            return
        place_terrain(m, c, shift, amplitude_scale)
        if c.hfield_id >= 0:  # the GPU holds its own copy of the elevations
            mujoco.mjr_uploadHField(m, self.renderer._mjr_context, c.hfield_id)
        self._terrain = key

    def render(self, state: BatchState, shift=(0.0, 0.0), amplitude_scale: float = 1.0) -> np.ndarray:
        """An (H, W, 3) uint8 frame of environment 0 of ``state``."""
        self._set_terrain(np.asarray(shift, dtype=float), amplitude_scale)
        d = self.data
        pose_into(self.compiled, d, state)
        self.camera.lookat[:] = state.base_pos[0]
        self.renderer.update_scene(d, camera=self.camera)
        return self.renderer.render().copy()

    def close(self):
        """Free the OpenGL context."""
        self.renderer.close()
