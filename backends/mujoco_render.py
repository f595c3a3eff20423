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

from skatesim.backends.base import BatchState  # noqa: E402
from skatesim.backends.mujoco_compile import compile_scene  # noqa: E402
from skatesim.description import Scene  # noqa: E402


def terrain_into(compiled, shift, amplitude_scale: float) -> None:
    """An episode's terrain shift and amplitude scale, into the drawn model."""
    m, pos = compiled.model, compiled.terrain_pos0.copy()
    pos[:2] += shift
    if compiled.hfield_id >= 0:
        m.hfield_size[compiled.hfield_id, 2] = max(compiled.hfield_elevation * amplitude_scale, 1e-9)
        pos[2] = compiled.hfield_zmin * amplitude_scale
    m.geom_pos[compiled.terrain_geom_id] = pos


def pose_into(compiled, data: mujoco.MjData, state: BatchState, env: int = 0) -> None:
    """Put environment ``env``'s pose of ``state`` into ``data`` and run mj_forward."""
    data.qpos[:3] = state.base_pos[env]
    data.qpos[3:7] = state.base_quat[env]
    data.qpos[compiled.qpos_index] = state.joint_pos[env]
    mujoco.mj_forward(compiled.model, data)


class SceneRenderer:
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
        terrain_into(c, shift, amplitude_scale)
        if c.hfield_id >= 0:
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
        self.renderer.close()
