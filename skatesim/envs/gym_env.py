"""One skating environment through the Gymnasium API.

Like Gymnasium's ``Ant-v5``, behaviour is set by constructor arguments with
documented defaults (any :class:`~skatesim.envs.config.EnvConfig` field), the
standard ``reset(seed=...)`` / ``step`` contract holds, and the episode's
1000-step limit is reported as truncation. Actions are ``MultiDiscrete([3] *
A)``: index 0, 1, 2 mean -eps, 0, +eps on each reference.
"""
from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from skatesim.envs.batch import SkateBatchEnv
from skatesim.envs.config import EnvConfig


def gym_to_ternary(action, shape: tuple[int, ...]) -> np.ndarray:
    """Gymnasium's MultiDiscrete(3) indices {0, 1, 2} as the core's {-1, 0, +1}."""
    a = np.asarray(action)
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape}, got {a.shape}")
    if not np.all(np.isin(a, (0, 1, 2))):
        raise ValueError(f"action entries must be in {{0, 1, 2}} (MultiDiscrete 3), got {np.unique(a).tolist()}")
    return a.astype(np.int64) - 1


class SkateEnv(gym.Env):
    """One skating environment with Gymnasium's Env API and MultiDiscrete(3) actions."""
    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, task: str = "skate-straight", system: str = "ss", backend: str = "mujoco",
                 render_mode: str | None = None, width: int = 480, height: int = 360, **config):
        """
        Args:
            task: "skate-straight" or "skate-to-goal".
            system: "ss", "fs-cs" or "fs-js".
            backend: "mujoco" (default) or "pybullet".
            render_mode: None or "rgb_array" (MuJoCo offscreen, whatever the backend).
            **config: any other EnvConfig field (ik_mode, friction_range, ...);
                num_envs is always 1 here.
        """
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        config.pop("num_envs", None)
        self.cfg = EnvConfig.for_task(task, system=system, backend=backend, num_envs=1, **config)
        self.core = SkateBatchEnv(self.cfg, auto_reset=False)
        self.render_mode = render_mode
        self._size = (width, height)
        self._renderer = None
        n = self.core.num_obs
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float32)
        self.action_space = spaces.MultiDiscrete([3] * self.core.num_actions)
        self.observation_names = self.core.layout.names

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start a new episode; returns (observation, info)."""
        super().reset(seed=seed)
        if seed is not None:
            self.core.rng = np.random.default_rng(seed)
        self.core.reset_envs(np.array([0]))
        return self.core.observe()[0], {}

    def step(self, action):
        """One control step; returns (obs, reward, terminated, truncated, info)."""
        a = gym_to_ternary(action, (self.core.num_actions,))
        obs, reward, terminated, truncated, info = self.core.step(a[None])
        info_out = {"success": bool(info["success"][0]), "fell": bool(info["fell"][0]),
                    "diverged": bool(info["diverged"][0])}
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), info_out

    def render(self):
        """The current frame as an RGB array (None unless render_mode is 'rgb_array')."""
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            from skatesim.backends.mujoco_render import SceneRenderer

            self._renderer = SceneRenderer(self.core.scene, *self._size)
        s = self.core.state
        return self._renderer.render(s.subset([0]), shift=self.core.sim.shift[0],
                                     amplitude_scale=self.core.sim.amplitude_scale[0])

    def close(self):
        """Release the renderer and the backend."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self.core.close()
