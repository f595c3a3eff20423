"""Skate to a goal: reward the decrease of the planar distance to it.

Phi(s) = -|p_b - p_g| in the plane (the paper assumes z_g = z_b), so
F = d - d'. Reaching within ``success_radius`` ends the episode (success).
``success_bonus`` (0 in the paper) is added to the reward of the step that
succeeds: progress alone pays a near miss of the circle almost as well as a hit.
The observation gains the goal's coordinates, the negative distance and the
angle from the body's heading to the goal direction.
"""
from __future__ import annotations

import numpy as np

from skatesim.arrays import array_namespace
from skatesim.rotations import wrap_angle, yaw_of
from skatesim.systems.base import DEFAULT_GOAL


class SkateToGoal:
    """Skate to a goal point: reward is progress toward it; success within ``success_radius``.
    Arrays in are numpy arrays or torch tensors; the results are of the same kind."""
    name = "skate-to-goal"
    obs_names = ("goal_x", "goal_y", "goal_z", "neg_goal_distance", "goal_heading_angle")
    has_success = True
    # the paper trains it on a sinusoid of amplitude 0.1 m with mu in [0.5, 1]
    paper_env: dict = {"friction_range": (0.5, 1.0), "terrain_amplitude": 0.1}

    def __init__(self, control_dt: float, goal=DEFAULT_GOAL, success_radius: float = 0.2,
                 goal_z: float = 0.0, success_bonus: float = 0.0):
        if not success_radius > 0:
            raise ValueError(f"success_radius must be positive, got {success_radius}")
        if not success_bonus >= 0:
            raise ValueError(f"success_bonus must be >= 0, got {success_bonus}")
        self.success_bonus = float(success_bonus)
        self.control_dt = float(control_dt)
        self.goal = np.array(goal, dtype=float)
        self.success_radius = float(success_radius)
        self.goal_z = float(goal_z)
        self._gx, self._gy = float(self.goal[0]), float(self.goal[1])  # plain floats: a numpy scalar
        # minus a tensor would turn the tensor into a numpy array
        self._goal3 = np.array([*self.goal, self.goal_z])  # kept: the torch namespace caches it on the device

    @classmethod
    def from_settings(cls, cfg, control_dt: float, standing_height: float) -> "SkateToGoal":
        """The config's goal, circle and bonus; the goal's height is the robot's standing height."""
        return cls(control_dt, goal=cfg.goal, success_radius=cfg.success_radius,
                   success_bonus=cfg.success_bonus, goal_z=standing_height)

    def distance(self, pos: np.ndarray) -> np.ndarray:
        """Horizontal distance (m) from each position to the goal."""
        xp = array_namespace(pos)
        return xp.norm(pos[:, :2] - xp.const(self.goal), axis=1)

    def reset(self, env_ids, base_pos: np.ndarray) -> None:
        """Nothing to reset: the goal is fixed."""
        pass

    def reward(self, prev_pos: np.ndarray, pos: np.ndarray) -> np.ndarray:
        """Decrease in distance to the goal (m) over the last control step, plus
        ``success_bonus`` where this step reached the goal."""
        progress = self.distance(prev_pos) - self.distance(pos)
        if self.success_bonus:  # the paper's reward (no bonus) skips the second distance
            return progress + self.success_bonus * self.success(pos)
        return progress

    def observe(self, base_pos: np.ndarray, base_quat: np.ndarray) -> np.ndarray:
        """Goal (x, y, z), negative distance (m) and heading error to the goal (rad), (N, 5)."""
        xp = array_namespace(base_pos)
        n = len(base_pos)
        d = self.distance(base_pos)
        to_goal = xp.arctan2(self._gy - base_pos[:, 1], self._gx - base_pos[:, 0])
        ang = wrap_angle(to_goal - yaw_of(base_quat))
        goal = xp.broadcast_to(xp.const(self._goal3), (n, 3))
        return xp.column_stack([goal, -d, ang])

    def success(self, base_pos: np.ndarray) -> np.ndarray:
        """Whether each base is within ``success_radius`` of the goal."""
        return self.distance(base_pos) < self.success_radius
