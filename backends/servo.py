"""The state a backend hands out and the one servo law every engine shares: the reference
slew toward the targets at the joints' speed limit, the PD torque, and a control step's
:class:`ServoPlan` (what the base class gives an engine's ``_step``)."""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from skatesim.arrays import array_namespace


@dataclass
class BatchState:
    """State of N environments. Frames: world, z up; quaternions (w, x, y, z);
    both base velocities are expressed in the world frame."""

    base_pos: np.ndarray  # (N, 3)
    base_quat: np.ndarray  # (N, 4)
    base_lin_vel: np.ndarray  # (N, 3)
    base_ang_vel: np.ndarray  # (N, 3)
    joint_pos: np.ndarray  # (N, n_joints), description order
    joint_vel: np.ndarray  # (N, n_joints)
    # Contact flags, true if it happened at any physics step of the last control step
    torso_contact: np.ndarray  # (N,) the root body touched the ground
    nonskate_contact: np.ndarray  # (N,) any body but the skate wheels touched the ground
    self_contact: np.ndarray  # (N,) two bodies of the robot touched

    def copy(self) -> "BatchState":
        """A deep copy (every array copied)."""
        return BatchState(**{f.name: getattr(self, f.name).copy() for f in fields(self)})

    def subset(self, idx) -> "BatchState":
        """The state of the environments ``idx`` (numpy indexing)."""
        return BatchState(**{f.name: getattr(self, f.name)[idx] for f in fields(self)})


def slewed_references(ref: np.ndarray, target: np.ndarray, vmax: np.ndarray,
                      dt: float, decimation: int) -> np.ndarray:
    """Servo references for each physics step of one control step.

    The reference moves toward the target at most ``vmax * dt`` per physics
    step (the joint speed rating). Returns (N, decimation, n_act)."""
    k = np.arange(1, decimation + 1)[None, :, None]
    step = vmax[None, None, :] * dt * k
    delta = (target - ref)[:, None, :]
    return ref[:, None, :] + np.clip(delta, -step, step)


def pd_torque(ref, q, qd, kp, kd, tau_max):
    """The PD servo law (see :class:`~skatesim.description.Actuator`)."""
    return np.clip(kp * (ref - q) - kd * qd, -tau_max, tau_max)


@dataclass
class ServoPlan:
    """One control step's servo references: slewed from ``start`` toward ``target`` (both
    (N, n_actuators), numpy or device tensors), or the explicit ``rows`` (N, decimation,
    n_actuators) of :meth:`Backend.step_references`. Host engines step :meth:`rows_per_step`;
    an engine may slew on its device from ``start`` and ``target`` instead."""
    start: object
    target: object
    vmax: np.ndarray
    dt: float
    decimation: int
    end_limit: np.ndarray  # vmax * dt * decimation: how far the references move in the whole step
    rows: np.ndarray | None = None
    explicit: bool = False  # the rows were given (step_references), not slewed

    @classmethod
    def from_rows(cls, rows: np.ndarray, vmax: np.ndarray, dt: float) -> "ServoPlan":
        """A plan of given per-physics-step references (no slew)."""
        return cls(rows[:, 0], rows[:, -1], vmax, dt, rows.shape[1], vmax * dt * rows.shape[1], rows, explicit=True)

    def rows_per_step(self) -> np.ndarray:
        """(N, decimation, n_actuators) host references, one row per physics step (computed once)."""
        if self.rows is None:
            self.rows = slewed_references(array_namespace(self.start).host(self.start),
                                          array_namespace(self.target).host(self.target),
                                          self.vmax, self.dt, self.decimation)
        return self.rows

    def end(self):
        """The references after the step, in the namespace of ``start``: the slew's last row."""
        if self.rows is not None:
            return self.rows[:, -1].copy()
        xp = array_namespace(self.start)
        lim = xp.const(self.end_limit)  # slewed_references' last row, k = decimation
        return self.start + xp.clip(self.target - self.start, -lim, lim)
