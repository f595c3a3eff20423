"""Skate straight: reward the body's +x velocity.

The paper's potential Phi(s) = x_b / dt with gamma = 1 gives the shaping reward
F = (x_b' - x_b) / dt, the body's mean x velocity over the control step.
"""
from __future__ import annotations

import numpy as np

from skatesim.arrays import array_namespace


class SkateStraight:
    """Skate forward: reward is the base's forward (x) speed; no success condition.
    Arrays in are numpy arrays or torch tensors; the results are of the same kind."""
    name = "skate-straight"
    obs_names: tuple[str, ...] = ()
    has_success = False
    paper_env: dict = {}  # flat ground, mu = 1: EnvConfig's defaults

    def __init__(self, control_dt: float):
        self.control_dt = float(control_dt)

    @classmethod
    def from_settings(cls, cfg, control_dt: float, standing_height: float) -> "SkateStraight":
        """The task for a config: only the control period matters."""
        return cls(control_dt)

    def reset(self, env_ids, base_pos: np.ndarray) -> None:
        """Nothing to reset: the task keeps no per-episode state."""
        pass

    def reward(self, prev_pos: np.ndarray, pos: np.ndarray) -> np.ndarray:
        """Forward speed (m/s) of each base over the last control step."""
        return (pos[:, 0] - prev_pos[:, 0]) / self.control_dt

    def observe(self, base_pos: np.ndarray, base_quat: np.ndarray) -> np.ndarray:
        """No task observations: an (N, 0) array."""
        return array_namespace(base_pos).zeros((len(base_pos), 0))

    def success(self, base_pos: np.ndarray) -> np.ndarray:
        """Never succeeds: all False."""
        xp = array_namespace(base_pos)
        return xp.zeros(len(base_pos), dtype=xp.bool)
