"""Forward kinematics from the robot description alone (no simulator).

Batched over any leading shape: joint vectors ``q`` of shape (..., n_joints)
in the description's joint order give body and site poses in the root body's
frame as rotation matrices (..., 3, 3) and positions (..., 3). ``q`` may be a
numpy array or a torch tensor (the env core on a device); results are of its kind.
"""
from __future__ import annotations

import numpy as np

from skatesim.arrays import array_namespace, is_tensor
from skatesim.description import Robot
from skatesim.rotations import quat_to_matrix

_EYE3 = np.eye(3)


def _axis_rotation(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rodrigues: rotation matrices (..., 3, 3) about a fixed unit axis."""
    x, y, z = (float(a) for a in axis)  # plain floats: a numpy scalar times a tensor leaves torch
    xp = array_namespace(angle)
    c, s = xp.cos(angle), xp.sin(angle)
    C = 1.0 - c
    R = xp.empty(angle.shape + (3, 3), dtype=c.dtype)
    R[..., 0, 0] = c + x * x * C
    R[..., 0, 1] = x * y * C - z * s
    R[..., 0, 2] = x * z * C + y * s
    R[..., 1, 0] = y * x * C + z * s
    R[..., 1, 1] = c + y * y * C
    R[..., 1, 2] = y * z * C - x * s
    R[..., 2, 0] = z * x * C - y * s
    R[..., 2, 1] = z * y * C + x * s
    R[..., 2, 2] = c + z * z * C
    return R


class ForwardKinematics:
    """Precomputes the chain once; ``bodies(q)`` and ``site(q, name)`` are batched."""

    def __init__(self, robot: Robot):
        self.robot = robot
        self.joint_index = {n: i for i, n in enumerate(robot.joint_names)}
        self._chain = []  # (name, parent, R0, p0, [(kind, axis, idx)])
        for b in robot.bodies:
            joints = [(j.kind, np.array(j.axis), self.joint_index[j.name]) for j in b.joints]
            self._chain.append((b.name, b.parent, quat_to_matrix(b.quat), np.array(b.pos), joints))
        self._sites = {
            s.name: (b.name, quat_to_matrix(s.quat), np.array(s.pos))
            for b in robot.bodies for s in b.sites
        }

    def bodies(self, q: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """(R, p) of every body in the root frame at joint vector(s) ``q`` (..., n_joints)."""
        q = q if is_tensor(q) else np.asarray(q, dtype=float)
        xp, c = array_namespace(q), array_namespace(q).const
        lead = tuple(q.shape[:-1])
        out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for name, parent, R0, p0, joints in self._chain:
            if parent is None:
                R = xp.copy(xp.broadcast_to(c(_EYE3), lead + (3, 3)))
                p = xp.zeros(lead + (3,), dtype=q.dtype)
            else:
                Rp, pp = out[parent]
                R = Rp @ c(R0)
                p = pp + Rp @ c(p0)
            for kind, axis, idx in joints:
                if kind == "hinge":
                    R = R @ _axis_rotation(axis, q[..., idx])
                else:
                    p = p + (R @ c(axis)) * q[..., idx, None]
            out[name] = (R, p)
        return out

    def site(self, q: np.ndarray, name: str, bodies=None) -> tuple[np.ndarray, np.ndarray]:
        """(R, p) of site ``name`` in the root frame; ``bodies`` reuses a :meth:`bodies` result."""
        body, Rs, ps = self._sites[name]
        Rb, pb = (bodies or self.bodies(q))[body]
        c = array_namespace(Rb).const
        return Rb @ c(Rs), pb + Rb @ c(ps)

    def skate_states(self, q: np.ndarray) -> np.ndarray:
        """Skate (x, y, z, phi) in the root frame, shape (..., n_skates, 4).

        phi is the yaw of the skate's rolling direction (site x axis) about the
        root frame's z axis."""
        bodies = self.bodies(q)
        out = []
        for s in self.robot.skate_sites:
            R, p = self.site(q, s, bodies)
            xp = array_namespace(p)
            phi = xp.arctan2(R[..., 1, 0], R[..., 0, 0])
            out.append(xp.concatenate([p, phi[..., None]], axis=-1))
        return xp.stack(out, axis=-2)
