"""Small quaternion helpers on (w, x, y, z) arrays, batched over leading axes."""
from __future__ import annotations

import numpy as np


def yaw_of(quat) -> np.ndarray:
    """Heading (rad) of (..., 4) quaternions."""
    w, x, y, z = np.moveaxis(np.asarray(quat), -1, 0)
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def up_z(quat) -> np.ndarray:
    """z component of the body's z axis in the world (1 upright, < 0 flipped)."""
    w, x, y, z = np.moveaxis(np.asarray(quat), -1, 0)
    return 1 - 2 * (x * x + y * y)


def rotate(quat: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (N, 3) by unit quaternions (N, 4): body frame -> world."""
    w, u = quat[:, :1], quat[:, 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def rotate_inverse(quat: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Express world vectors v (N, 3) in the frames of quaternions (N, 4)."""
    return rotate(quat * np.array([1.0, -1.0, -1.0, -1.0]), v)


def wrap_angle(a):
    """Angle(s) wrapped to [-pi, pi) (rad)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi
