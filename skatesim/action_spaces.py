"""The paper's discrete action spaces: per dimension {-1, 0, +1} times eps on a reference.

Three realisations behind one interface (``num_actions``, ``reset``, ``apply``):
- ``ss``: skate references are the simple system's slide/yaw servo targets;
- ``fs-cs``: the same skate references, through inverse kinematics, to joints;
- ``fs-js``: the 28 joint references directly, bounded by the joint limits.

Skate references are offsets (dx, dy, dz, dphi) from the nominal skate state,
kept on the lattice of exact multiples of eps inside a box (so an IK table can
be keyed by integers). A box dimension whose low equals its high is fixed and
carries no action: the straight task's box moves only y and phi, 8 actions.
"""
from __future__ import annotations

import numpy as np

from skatesim.description import Robot
from skatesim.ik import SkateBox, SkateIKMode


class ActionError(ValueError):
    """Actions of the wrong shape or outside {-1, 0, 1}."""


def check_actions(actions, num_envs: int, num_actions: int) -> np.ndarray:
    """Actions as int8 (num_envs, num_actions) in {-1, 0, 1}, or ActionError naming what is wrong."""
    a = np.asarray(actions)
    if a.shape != (num_envs, num_actions):
        raise ActionError(f"actions must have shape ({num_envs}, {num_actions}), got {a.shape}")
    if not np.all(np.isfinite(a)) or not np.all(np.isin(a, (-1, 0, 1))):
        bad = a[~np.isin(a, (-1, 0, 1))] if np.all(np.isfinite(a)) else a[~np.isfinite(a)]
        raise ActionError(f"actions must be in {{-1, 0, 1}}, got value(s) {np.unique(bad)[:5].tolist()}")
    return a.astype(np.int8)


class SkateActions:
    """Skate-space references (ss and fs-cs). ``ik`` maps absolute skate
    references (N, 4, 4) to joint targets; None means the simple system."""

    def __init__(self, robot: Robot, num_envs: int, box: SkateBox | None = None, ik: SkateIKMode | None = None,
                 nominal: np.ndarray | None = None):
        self.robot, self.num_envs = robot, num_envs
        self.box = box or SkateBox()
        self.ik = ik
        self.nominal = nominal
        if ik is not None and nominal is None:
            raise ValueError("the fs-cs action space needs the nominal skate states")
        self.active = np.array(self.box.hi) > np.array(self.box.lo)
        self.num_actions = 4 * int(self.active.sum())
        self.index = np.zeros((num_envs, 4, 4), dtype=int)  # lattice indices of the offsets
        self._lo, self._hi = self.box.k_lo, self.box.k_hi
        self._eps = np.array(self.box.eps)

    @property
    def offsets(self) -> np.ndarray:
        """Skate offsets (N, 4, 4) from nominal: lattice index times eps."""
        return self.index * self._eps

    def reset(self, env_ids) -> None:
        """Envs ``env_ids`` back to the nominal skate references (and the IK's warm start)."""
        self.index[env_ids] = 0
        if self.ik is not None:  # a live IK restarts its warm start at the nominal pose
            self.ik.reset(env_ids)

    def apply(self, actions) -> np.ndarray:
        """Move each lattice index by the action, clipped to the box; the new targets."""
        a = check_actions(actions, self.num_envs, self.num_actions)
        self.index[:, :, self.active] += a.reshape(self.num_envs, 4, -1)
        np.clip(self.index, self._lo, self._hi, out=self.index)
        return self.targets()

    def targets(self) -> np.ndarray:
        """Servo targets (N, n_actuators): the offsets (ss) or their IK solution (fs-cs)."""
        off = self.offsets
        if self.ik is None:
            # the simple system's actuators: slide x, y, z and yaw per skate, in skate order
            return off.reshape(self.num_envs, -1)
        return self.ik.solve(self.nominal[None] + off)


class JointActions:
    """Joint-space references (fs-js): 28 targets moved by eps, inside the joint limits."""

    def __init__(self, robot: Robot, num_envs: int, eps: float = 0.01):
        self.robot, self.num_envs, self.eps = robot, num_envs, float(eps)
        if not eps > 0:
            raise ValueError(f"joint eps must be positive, got {eps}")
        joints = {j.name: j for j in robot.joints}
        names = robot.actuated_joint_names
        self.num_actions = len(names)
        self.start = np.array([robot.default_qpos.get(n, 0.0) for n in names])
        inf = np.inf
        self.low = np.array([joints[n].range[0] if joints[n].range else -inf for n in names])
        self.high = np.array([joints[n].range[1] if joints[n].range else inf for n in names])
        self.references = np.tile(self.start, (num_envs, 1))

    def reset(self, env_ids) -> None:
        """Envs ``env_ids`` back to the default joint references."""
        self.references[env_ids] = self.start

    def apply(self, actions) -> np.ndarray:
        """Move each joint reference by eps x action, within the joint limits; the new targets."""
        a = check_actions(actions, self.num_envs, self.num_actions)
        self.references += self.eps * a
        np.clip(self.references, self.low, self.high, out=self.references)
        return self.references.copy()

    def targets(self) -> np.ndarray:
        """The current joint references (N, 28), a copy."""
        return self.references.copy()
