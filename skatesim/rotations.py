"""Small quaternion helpers on (w, x, y, z) arrays (numpy or torch), batched over leading axes."""
from __future__ import annotations

import math
from typing import Sequence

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


# -- single (w, x, y, z) quaternions, as the description's poses are written --
def quat_from_rpy(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll); returns (w, x, y, z)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def quat_mul(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float, float]:
    """Hamilton product a * b of two (w, x, y, z) quaternions."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def quat_to_matrix(q: Sequence[float]) -> np.ndarray:
    """Unit quaternion (w, x, y, z) -> 3x3 rotation matrix."""
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def quat_from_matrix(R: np.ndarray) -> tuple[float, float, float, float]:
    """Rotation matrix -> unit quaternion (w, x, y, z), stable for any rotation."""
    t = np.trace(R)
    if t > 0:
        s = 2.0 * np.sqrt(1.0 + t)
        q = [s / 4, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0] * 4
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = s / 4
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q = np.array(q)
    return tuple(float(c) for c in q / np.linalg.norm(q))
