"""The paper's discrete action spaces: per dimension {-1, 0, +1} times eps on a reference.

Three realisations behind one interface (``num_actions``, ``reset``, ``apply``):
- ``ss``: skate references are the simple system's slide/yaw servo targets;
- ``fs-cs``: the same skate references, through inverse kinematics, to joints;
- ``fs-js``: the 28 joint references directly, bounded by the joint limits.

Skate references are offsets (dx, dy, dz, dphi) from the nominal skate state,
kept on the lattice of exact multiples of eps inside a box (so an IK table can
be keyed by integers). A box dimension whose low equals its high is fixed and
carries no action: the straight task's box moves only y and phi, 8 actions.

Each space keeps its references in one array namespace (``xp``, numpy by default;
torch on a device for the env core there, see ``skatesim/arrays.py``).
"""
from __future__ import annotations

import numpy as np

from skatesim.arrays import NUMPY
from skatesim.description import Robot
from skatesim.ik import SkateBox, SkateIKMode
from skatesim.ik.slew import TaskSpaceSlew


class ActionError(ValueError):
    """Actions of the wrong shape or outside {-1, 0, 1}."""


def check_actions(actions, num_envs: int, num_actions: int, xp=NUMPY):
    """Actions as int8 (num_envs, num_actions) in {-1, 0, 1}, or ActionError naming what
    is wrong; on the torch namespace a tensor on its device (checked there)."""
    if not xp.is_numpy:
        return _check_tensor_actions(actions, num_envs, num_actions, xp)
    a = np.asarray(actions)
    if a.shape != (num_envs, num_actions):
        raise ActionError(f"actions must have shape ({num_envs}, {num_actions}), got {a.shape}")
    if not np.all(np.isfinite(a)) or not np.all(np.isin(a, (-1, 0, 1))):
        bad = a[~np.isin(a, (-1, 0, 1))] if np.all(np.isfinite(a)) else a[~np.isfinite(a)]
        raise ActionError(f"actions must be in {{-1, 0, 1}}, got value(s) {np.unique(bad)[:5].tolist()}")
    return a.astype(np.int8)


def _check_tensor_actions(actions, num_envs: int, num_actions: int, xp):
    """check_actions on a torch namespace: one device-side test, the message built on the
    host only when it fails."""
    a = xp.asarray(actions)
    if a.is_complex():
        raise ActionError(f"actions must be real numbers in {{-1, 0, 1}}, got dtype {a.dtype}")
    if tuple(a.shape) != (num_envs, num_actions):
        raise ActionError(f"actions must have shape ({num_envs}, {num_actions}), got {tuple(a.shape)}")
    if not bool(((a == -1) | (a == 0) | (a == 1)).all()):
        check_actions(xp.host(a), num_envs, num_actions)  # raises, naming the values
    return a.to(xp.int8)


class SkateActions:
    """Skate-space references (ss and fs-cs). ``ik`` maps absolute skate
    references (N, 4, 4) to joint targets; None means the simple system. ``slew`` (fs-cs,
    reference_slew 'task'): the lattice references pass through it before the IK, and the
    joint targets are its solution."""

    def __init__(self, robot: Robot, num_envs: int, box: SkateBox | None = None, ik: SkateIKMode | None = None,
                 nominal: np.ndarray | None = None, xp=NUMPY, slew: TaskSpaceSlew | None = None):
        self.robot, self.num_envs = robot, num_envs
        self.box = box or SkateBox()
        self.ik = ik
        self.slew = slew
        self.nominal = nominal
        self.xp = xp
        if ik is not None and nominal is None:
            raise ValueError("the fs-cs action space needs the nominal skate states")
        self.active = np.array(self.box.hi) > np.array(self.box.lo)
        self.num_actions = 4 * int(self.active.sum())
        self.index = xp.zeros((num_envs, 4, 4), dtype=xp.int64)  # lattice indices of the offsets
        self._active = xp.const(self.active)
        self._lo, self._hi = xp.const(self.box.k_lo.astype(np.int64)), xp.const(self.box.k_hi.astype(np.int64))
        self._eps = xp.const(np.array(self.box.eps))

    @property
    def offsets(self) -> np.ndarray:
        """Skate offsets (N, 4, 4) from nominal: lattice index times eps."""
        return self.index * self._eps

    def reset(self, env_ids) -> None:
        """Envs ``env_ids`` back to the nominal skate references (and the IK's warm start)."""
        self.index[env_ids] = 0
        if self.ik is not None:  # a live IK restarts its warm start at the nominal pose
            self.ik.reset(env_ids)
        if self.slew is not None:
            self.slew.reset(env_ids)

    def apply(self, actions) -> np.ndarray:
        """Move each lattice index by the action, clipped to the box; the new targets."""
        xp = self.xp
        a = check_actions(actions, self.num_envs, self.num_actions, xp)
        self.index[:, :, self._active] += a.reshape(self.num_envs, 4, -1)
        xp.clip(self.index, self._lo, self._hi, out=self.index)
        if self.slew is not None:  # one control step of the slew toward the new references
            self.slew(self.offsets)
        return self.targets()

    def targets(self) -> np.ndarray:
        """Servo targets (N, n_actuators): the offsets (ss) or their IK solution (fs-cs)."""
        if self.ik is None:
            # the simple system's actuators: slide x, y, z and yaw per skate, in skate order
            return self.offsets.reshape(self.num_envs, -1)
        if self.slew is not None:
            return self.slew.targets()
        # on xp: the table by the integers themselves, the live modes from nominal + index * eps
        return self.ik.solve_index(self.index, self.nominal)


class JointActions:
    """Joint-space references (fs-js): 28 targets moved by eps, inside the joint limits."""

    def __init__(self, robot: Robot, num_envs: int, eps: float = 0.01, xp=NUMPY):
        self.robot, self.num_envs, self.eps = robot, num_envs, float(eps)
        self.xp = xp
        if not eps > 0:
            raise ValueError(f"joint eps must be positive, got {eps}")
        joints = {j.name: j for j in robot.joints}
        names = robot.actuated_joint_names
        self.num_actions = len(names)
        self.start = np.array([robot.default_qpos.get(n, 0.0) for n in names])
        inf = np.inf
        self.low = np.array([joints[n].range[0] if joints[n].range else -inf for n in names])
        self.high = np.array([joints[n].range[1] if joints[n].range else inf for n in names])
        self._start, self._low, self._high = (xp.const(a) for a in (self.start, self.low, self.high))
        self.references = xp.asarray(np.tile(self.start, (num_envs, 1)))

    def reset(self, env_ids) -> None:
        """Envs ``env_ids`` back to the default joint references."""
        self.references[env_ids] = self._start

    def apply(self, actions) -> np.ndarray:
        """Move each joint reference by eps x action, within the joint limits; the new targets."""
        xp = self.xp
        a = check_actions(actions, self.num_envs, self.num_actions, xp)
        if not xp.is_numpy:  # torch makes float32 of float x int8; numpy float64, as the references
            a = a.to(self.references.dtype)
        self.references += self.eps * a
        xp.clip(self.references, self._low, self._high, out=self.references)
        return xp.copy(self.references)

    def targets(self) -> np.ndarray:
        """The current joint references (N, 28), a copy."""
        return self.xp.copy(self.references)
