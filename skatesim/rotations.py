"""Small quaternion helpers on (w, x, y, z) arrays (numpy or torch), batched over leading axes."""
from __future__ import annotations

import numpy as np

from skatesim.arrays import array_namespace, is_tensor


def _arr(x):
    """Tensors as they are; anything else as a numpy array."""
    return x if is_tensor(x) else np.asarray(x)


def yaw_of(quat):
    """Heading (rad) of (..., 4) quaternions."""
    q = _arr(quat)
    xp = array_namespace(q)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return xp.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def up_z(quat):
    """z component of the body's z axis in the world (1 upright, < 0 flipped)."""
    q = _arr(quat)
    x, y = q[..., 1], q[..., 2]
    return 1 - 2 * (x * x + y * y)


def rotate(quat, v):
    """Rotate vectors v (N, 3) by unit quaternions (N, 4): body frame -> world."""
    xp = array_namespace(quat)
    w, u = quat[:, :1], quat[:, 1:]
    t = 2.0 * xp.cross(u, v)
    return v + w * t + xp.cross(u, t)


_CONJ = np.array([1.0, -1.0, -1.0, -1.0])


def rotate_inverse(quat, v):
    """Express world vectors v (N, 3) in the frames of quaternions (N, 4)."""
    return rotate(quat * array_namespace(quat).const(_CONJ), v)


def wrap_angle(a):
    """Angle(s) wrapped to [-pi, pi) (rad)."""
    return (_arr(a) + np.pi) % (2 * np.pi) - np.pi
