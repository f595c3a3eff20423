"""Skate references slewed in task space, so that their IK joint targets respect the joints' speed.

The backends slew each joint reference on its own toward its target at the joint's speed
limit. When one joint of a limb saturates, the limb's other joints arrive first and the skate
passes through poses the policy never asked for: a y step of a skate becomes partly a yaw
step. :class:`TaskSpaceSlew` instead moves each skate, per control step, the fraction of the
way to its reference that its most loaded joint can cover in that step, in the reference's own
direction, so the joint targets it hands on never saturate the backends' slew.

It runs in the array namespace of its references (numpy, or torch tensors on their device),
as the IK does.
"""
from __future__ import annotations

import numpy as np

from skatesim.arrays import NUMPY
from skatesim.ik.modes import SkateIKMode

# the IK is not linear in the references: each skate's fraction is shrunk this many times at most
SLEW_ITERATIONS = 6
SLEW_TOLERANCE = 1e-6  # relative excess over the joint budget accepted as fitting


class TaskSpaceSlew:
    """Per-env skate offsets (N, S, 4) from ``ik.nominal`` that follow the wanted offsets at most
    as fast as ``vmax`` rad/s per joint allows in ``control_dt``. ``ik`` must solve references
    off the action lattice (the function mode): slewed offsets are no lattice points."""

    def __init__(self, ik: SkateIKMode, control_dt: float, vmax: float, num_envs: int = 1, xp=NUMPY):
        if not vmax > 0 or not control_dt > 0:
            raise ValueError(f"the task-space slew needs a positive joint speed and control period, "
                             f"got vmax {vmax} and control_dt {control_dt}")
        self.ik, self.xp, self.num_envs = ik, xp, num_envs
        self.budget = float(vmax) * float(control_dt)  # rad per joint per control step
        self._nominal = xp.const(np.asarray(ik.nominal, dtype=float))
        self.offsets = xp.zeros((num_envs,) + tuple(self._nominal.shape))
        # the IK's solution at the nominal references: where every episode starts
        self._q0 = ik.solve_limbs(xp.tile(self._nominal[None], (num_envs, 1, 1)))[:1]
        self.q = xp.copy(xp.tile(self._q0, (num_envs, 1, 1)))  # (N, S, J) joints of ``offsets``

    def reset(self, env_ids=None) -> None:
        """Envs ``env_ids`` (default all) back to the nominal references (and the IK's warm start)."""
        ids = slice(None) if env_ids is None else self.xp.asarray(env_ids)
        self.offsets[ids] = 0.0
        self.q[ids] = self._q0[0]
        self.ik.reset(env_ids)

    def __call__(self, want):
        """The next slewed offsets (N, S, 4) toward ``want`` (N, S, 4); ``self.q`` holds their
        per-skate joint solution."""
        xp = self.xp
        n, s = self.offsets.shape[0], self.offsets.shape[1]
        frac = xp.ones((n, s))
        for _ in range(SLEW_ITERATIONS):
            step = self.offsets + frac[:, :, None] * (want - self.offsets)
            q = self.ik.solve_limbs(self._nominal[None] + step)
            load = xp.amax(xp.abs(q - self.q), axis=-1)  # (N, S) the worst joint per skate
            over = load > self.budget * (1 + SLEW_TOLERANCE)
            if not bool(over.any()):
                break
            frac = xp.where(over, frac * self.budget / xp.maximum(load, self.budget), frac)
        self.offsets, self.q = step, q
        return step

    def targets(self):
        """The joint targets (N, n_actuated) of the current slewed offsets."""
        return self.ik.kin.actuated(self.q)
