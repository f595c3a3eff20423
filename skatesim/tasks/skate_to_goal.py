"""Skate to a goal: reward the decrease of the planar distance to it.

Phi(s) = -|p_b - p_g| in the plane (the paper assumes z_g = z_b), so
F = d - d'. Reaching within ``success_radius`` ends the episode (success).
The observation gains the goal's coordinates, the negative distance and the
angle from the body's heading to the goal direction.
"""
from __future__ import annotations

import numpy as np

from skatesim.rotations import wrap_angle, yaw_of
from skatesim.systems import DEFAULT_GOAL


class SkateToGoal:
    """Skate to a goal point: reward is progress toward it; success within ``success_radius``."""
    name = "skate-to-goal"
    obs_names = ("goal_x", "goal_y", "goal_z", "neg_goal_distance", "goal_heading_angle")
    has_success = True

    def __init__(self, control_dt: float, goal=DEFAULT_GOAL, success_radius: float = 0.2,
                 goal_z: float = 0.0):
        if not success_radius > 0:
            raise ValueError(f"success_radius must be positive, got {success_radius}")
        self.control_dt = float(control_dt)
        self.goal = np.array(goal, dtype=float)
        self.success_radius = float(success_radius)
        self.goal_z = float(goal_z)

    def distance(self, pos: np.ndarray) -> np.ndarray:
        """Horizontal distance (m) from each position to the goal."""
        return np.linalg.norm(pos[:, :2] - self.goal, axis=1)

    def reset(self, env_ids, base_pos: np.ndarray) -> None:
        """Nothing to reset: the goal is fixed."""
        pass

    def reward(self, prev_pos: np.ndarray, pos: np.ndarray) -> np.ndarray:
        """Decrease in distance to the goal (m) over the last control step."""
        return self.distance(prev_pos) - self.distance(pos)

    def observe(self, base_pos: np.ndarray, base_quat: np.ndarray) -> np.ndarray:
        """Goal (x, y, z), negative distance (m) and heading error to the goal (rad), (N, 5)."""
        n = len(base_pos)
        d = self.distance(base_pos)
        to_goal = np.arctan2(self.goal[1] - base_pos[:, 1], self.goal[0] - base_pos[:, 0])
        ang = wrap_angle(to_goal - yaw_of(base_quat))
        goal = np.broadcast_to(np.array([*self.goal, self.goal_z]), (n, 3))
        return np.column_stack([goal, -d, ang])

    def success(self, base_pos: np.ndarray) -> np.ndarray:
        """Whether each base is within ``success_radius`` of the goal."""
        return self.distance(base_pos) < self.success_radius
