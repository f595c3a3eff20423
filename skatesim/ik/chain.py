"""Kinematics of the skate chains: root -> skate site, seven hinges each.

A specialisation of :class:`skatesim.kinematics.ForwardKinematics` to the chains
the IK solves, built from the same bodies: poses, geometric Jacobians, skate
states (x, y, z, phi) from joints (which the env's observations use too), and
the task error between a site pose and a skate target.

``frames``, ``forward``, ``jacobian``, ``skate_states``, ``limb_q``, ``actuated`` and
``task_error`` take numpy arrays or torch tensors (the env core and the live IK on a
device, see ``skatesim/arrays.py``) and return them in the same namespace.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skatesim.arrays import array_namespace, is_tensor
from skatesim.description import Robot
from skatesim.rotations import quat_to_matrix


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """np.cross for (..., 3) arrays, without its overhead (this runs in the IK loop)."""
    xp = array_namespace(a)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return xp.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _matvec(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Batched A @ v for (..., m, n) and (..., n)."""
    return (A @ v[..., None])[..., 0]


def _homogeneous(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """4x4 transforms from rotations (..., 3, 3) and translations (..., 3)."""
    T = np.zeros(R.shape[:-2] + (4, 4))
    T[..., :3, :3], T[..., :3, 3], T[..., 3, 3] = R, p, 1.0
    return T


@dataclass(frozen=True)
class ChainConsts:
    """Constants of each skate chain, stacked over skates (leading axis).

    A chain is ``F_0 H_0(q_0) ... H_{J-1}(q_{J-1})`` with ``F_0`` the fixed
    transform root -> joint 0 and ``H_k = Rot(a_k, q_k) F_{k+1}`` (F_J: joint
    J-1 -> skate site). Rodrigues, ``Rot = a a^T + cos q (I - a a^T) + sin q [a]x``,
    makes ``H_k = B0_k + cos q_k B1_k + sin q_k B2_k`` with constant 4x4 B's,
    so a whole chain costs two trig calls, one fused sum and J matmuls.
    """

    base: np.ndarray  # (S, 4, 4) F_0
    B0: np.ndarray  # (S, J, 4, 4)
    B1: np.ndarray
    B2: np.ndarray
    axis: np.ndarray  # (S, J, 3, 1) joint axes in their own frames

    def take(self, idx: np.ndarray) -> "ChainConsts":
        """The constants of the skates ``idx`` (any integer index array of their namespace)."""
        return ChainConsts(self.base[idx], self.B0[idx], self.B1[idx], self.B2[idx],
                            self.axis[idx])

    def on(self, xp) -> "ChainConsts":
        """These constants in the namespace ``xp``: themselves on numpy, their (cached)
        device copies on torch."""
        if xp.is_numpy:
            return self
        return ChainConsts(*(xp.const(a) for a in (self.base, self.B0, self.B1, self.B2, self.axis)))


def _chain_consts(fixed: list[np.ndarray], axes: list[np.ndarray]) -> tuple[np.ndarray, ...]:
    """From the J+1 fixed 4x4 transforms and J unit axes of one chain."""
    B0, B1, B2 = [], [], []
    for k, a in enumerate(axes):
        aa = np.outer(a, a)
        K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        P0, P1, P2 = np.zeros((4, 4)), np.zeros((4, 4)), np.zeros((4, 4))
        P0[:3, :3], P0[3, 3] = aa, 1.0
        P1[:3, :3] = np.eye(3) - aa
        P2[:3, :3] = K
        nxt = fixed[k + 1]
        B0.append(P0 @ nxt), B1.append(P1 @ nxt), B2.append(P2 @ nxt)
    return fixed[0], np.array(B0), np.array(B1), np.array(B2), np.array(axes)[:, :, None]


class SkateKinematics:
    """Forward kinematics and Jacobians of the root -> skate-site chains.

    Walks the description from each skate site up to the root, merging the
    fixed body transforms between hinges (see :class:`ChainConsts`). Joint
    vectors are per skate: ``q_limbs`` has shape (..., n_skates, J) with the
    chain's joints in root-to-tip order (``joint_names[s]``).
    """

    def __init__(self, robot: Robot):
        self.robot = robot
        bodies = {b.name: b for b in robot.bodies}
        site_body = {s.name: (b.name, s) for b in robot.bodies for s in b.sites}
        actuated = robot.actuated_joint_names
        all_joints = {j.name: j for j in robot.joints}
        consts, names = [], []
        for sname in robot.skate_sites:
            bname, site = site_body[sname]
            chain = []
            b = bodies[bname]
            while b.parent is not None:
                chain.append(b)
                b = bodies[b.parent]
            T = np.eye(4)
            fixed, axes, jn = [], [], []
            for b in reversed(chain):
                T = T @ _homogeneous(quat_to_matrix(b.quat), np.array(b.pos))
                for j in b.joints:
                    if j.kind != "hinge":
                        raise ValueError(f"skate '{sname}': joint '{j.name}' is a {j.kind}; "
                                         "SkateKinematics handles hinge chains only")
                    fixed.append(T)
                    axes.append(np.array(j.axis))
                    jn.append(j.name)
                    T = np.eye(4)
            fixed.append(T @ _homogeneous(quat_to_matrix(site.quat), np.array(site.pos)))
            missing = [n for n in jn if n not in actuated]
            if missing:
                raise ValueError(f"skate '{sname}': chain joints {missing} are not actuated")
            consts.append(_chain_consts(fixed, axes))
            names.append(jn)
        counts = {len(n) for n in names}
        if len(counts) != 1:
            raise ValueError(f"skate chains have different joint counts {sorted(counts)}")
        self.n_skates = len(names)
        self.n_joints = counts.pop()
        self.joint_names = names
        self.consts = ChainConsts(*(np.array(c) for c in zip(*consts)))
        # (skate, k) -> column in the actuated vector
        self.actuated_index = np.array([[actuated.index(n) for n in jn] for jn in names])
        self.n_actuated = len(actuated)
        lo, hi = [], []
        for jn in names:
            r = [all_joints[n].range or (-np.inf, np.inf) for n in jn]
            lo.append([a for a, _ in r]), hi.append([b for _, b in r])
        self.lower, self.upper = np.array(lo), np.array(hi)
        self.nominal_q = np.array([[robot.default_qpos.get(n, 0.0) for n in jn] for jn in names])
        self.nominal_states = self.skate_states(self.nominal_q)
        # actuated joints off the skate chains (none on RoboSimian) hold their default
        self._default_actuated = np.array([robot.default_qpos.get(n, 0.0) for n in actuated])
        for arr in (self.nominal_q, self.nominal_states, self.lower, self.upper,
                    self.actuated_index, self._default_actuated):
            arr.setflags(write=False)  # shared by every solver of this robot

    # -- joint layouts -------------------------------------------------------
    def limb_q(self, q_actuated: np.ndarray) -> np.ndarray:
        """(..., n_actuated) -> (..., n_skates, J)."""
        if is_tensor(q_actuated):
            return q_actuated[..., array_namespace(q_actuated).const(self.actuated_index)]
        return np.asarray(q_actuated, dtype=float)[..., self.actuated_index]

    def actuated(self, q_limbs: np.ndarray) -> np.ndarray:
        """(..., n_skates, J) -> (..., n_actuated) in ``robot.actuated_joint_names``
        order; actuated joints off the skate chains hold their default position."""
        xp = array_namespace(q_limbs)
        out = xp.copy(xp.broadcast_to(xp.const(self._default_actuated), q_limbs.shape[:-2] + (self.n_actuated,)))
        out[..., xp.const(self.actuated_index)] = q_limbs
        return out

    # -- kinematics ----------------------------------------------------------
    def frames(self, q_limbs: np.ndarray, consts: ChainConsts | None = None) -> np.ndarray:
        """Root-frame 4x4 transforms (..., J + 1, 4, 4): joint k's frame for
        k < J, then the skate site. ``consts`` must broadcast against the
        leading shape of q (default: all skates, so q is (..., n_skates, J))."""
        q, c = self._on_namespace(q_limbs, consts)
        xp = array_namespace(q)
        lead, J = q.shape[:-1], self.n_joints
        H = c.B0 + xp.cos(q)[..., None, None] * c.B1 + xp.sin(q)[..., None, None] * c.B2
        T = xp.empty(lead + (J + 1, 4, 4), dtype=H.dtype)
        T[..., 0, :, :] = c.base
        for k in range(J):
            if xp.is_numpy:  # in place: this runs in the IK loop
                np.matmul(T[..., k, :, :], H[..., k, :, :], out=T[..., k + 1, :, :])
            else:
                T[..., k + 1, :, :] = T[..., k, :, :] @ H[..., k, :, :]
        return T

    def _on_namespace(self, q_limbs, consts: ChainConsts | None):
        """Joint vectors and chain constants in one namespace: numpy (float) as given,
        or torch tensors on q's device (the default constants cached there)."""
        c = self.consts if consts is None else consts
        if not is_tensor(q_limbs):
            return np.asarray(q_limbs, dtype=float), c
        xp = array_namespace(q_limbs)
        put = xp.const if consts is None else xp.asarray  # a fresh ``take`` is not cached
        return q_limbs, ChainConsts(*(put(a) for a in (c.base, c.B0, c.B1, c.B2, c.axis)))

    def forward(self, q_limbs: np.ndarray, consts: ChainConsts | None = None):
        """Site rotation (..., 3, 3) and position (..., 3) in the root frame."""
        T = self.frames(q_limbs, consts)[..., -1, :, :]
        return T[..., :3, :3], T[..., :3, 3]

    def jacobian(self, q_limbs: np.ndarray, consts: ChainConsts | None = None,
                 parts: bool = False):
        """Site pose and the geometric Jacobian (..., 6, J): rows (v, omega)
        in the root frame, column k = (a_k x (p - o_k), a_k). With ``parts``
        also the joint axes a and the offsets d = p - o from the joint origins
        to the site (..., J, 3), in the root frame."""
        q, c = self._on_namespace(q_limbs, consts)
        xp = array_namespace(q)
        T = self.frames(q, consts)
        J = self.n_joints
        R, p = T[..., J, :3, :3], T[..., J, :3, 3]
        a = (T[..., :J, :3, :3] @ c.axis)[..., 0]  # (..., J, 3)
        d = p[..., None, :] - T[..., :J, :3, 3]
        Jm = xp.empty(a.shape[:-2] + (6, J), dtype=a.dtype)
        ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
        dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
        Jm[..., 0, :] = ay * dz - az * dy
        Jm[..., 1, :] = az * dx - ax * dz
        Jm[..., 2, :] = ax * dy - ay * dx
        Jm[..., 3:, :] = xp.swapaxes(a, -1, -2)
        if parts:
            return R, p, Jm, a, d
        return R, p, Jm

    def skate_states(self, q_limbs: np.ndarray) -> np.ndarray:
        """(..., n_skates, J) -> skate (x, y, z, phi), (..., n_skates, 4)."""
        R, p = self.forward(q_limbs)
        xp = array_namespace(p)
        return xp.concatenate([p, xp.arctan2(R[..., 1, 0], R[..., 0, 0])[..., None]], axis=-1)


_KIN_CACHE: dict[int, tuple[Robot, SkateKinematics]] = {}


def chain_kinematics(robot: Robot) -> SkateKinematics:
    """One SkateKinematics per robot object (robots are not hashable; the
    entry keeps the robot alive, so its id is not reused while cached)."""
    hit = _KIN_CACHE.get(id(robot))
    if hit is None or hit[0] is not robot:
        if len(_KIN_CACHE) >= 16:
            _KIN_CACHE.pop(next(iter(_KIN_CACHE)))
        hit = (robot, SkateKinematics(robot))
        _KIN_CACHE[id(robot)] = hit
    return hit[1]


def nominal_skate_states(robot: Robot) -> np.ndarray:
    """(n_skates, 4) skate (x, y, z, phi) in the body frame at the default pose."""
    return chain_kinematics(robot).nominal_states.copy()


def skate_states_from_joints(robot: Robot, q_actuated: np.ndarray) -> np.ndarray:
    """Skate observations from actuated joint positions: (N, n_act) -> (N, n_skates, 4)."""
    kin = chain_kinematics(robot)
    q = np.asarray(q_actuated, dtype=float)
    if q.shape[-1:] != (kin.n_actuated,):
        raise ValueError(f"q_actuated must have shape (..., {kin.n_actuated}), got {q.shape}")
    return kin.skate_states(kin.limb_q(q))


def task_error(targets: np.ndarray, R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The 6-D error of site poses (R, p) against skate targets (x, y, z, phi).

    (..., 6): position error and the root-frame rotation vector taking the
    site frame R to the target frame Rz(phi) (log map of Rz(phi) R^T),
    written out entry by entry because it runs in the IK loop. numpy arrays or torch
    tensors (of one device)."""
    xp = array_namespace(p)
    e = xp.empty(p.shape[:-1] + (6,))
    e[..., :3] = targets[..., :3] - p
    c, s = xp.cos(targets[..., 3]), xp.sin(targets[..., 3])
    r = [[R[..., i, j] for j in range(3)] for i in range(3)]
    w0 = 0.5 * (r[1][2] - s * r[2][0] - c * r[2][1])
    w1 = 0.5 * (c * r[2][0] - s * r[2][1] - r[0][2])
    w2 = 0.5 * (s * (r[0][0] + r[1][1]) + c * (r[0][1] - r[1][0]))
    cos_t = 0.5 * (c * (r[0][0] + r[1][1]) + s * (r[1][0] - r[0][1]) + r[2][2] - 1.0)
    sin_t = xp.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    scale = xp.where(sin_t > 1e-12, xp.arctan2(sin_t, cos_t) / xp.maximum(sin_t, 1e-300), 1.0)
    e[..., 3], e[..., 4], e[..., 5] = w0 * scale, w1 * scale, w2 * scale
    return e
