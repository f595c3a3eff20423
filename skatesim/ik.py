"""Inverse kinematics for the skates: task-space references -> joint targets.

The policy acts on each skate's (x, y, z, phi) in the body frame (the paper's
Cartesian action space); the full robot needs 7 joint targets per limb. Each
skate has 6 constraints: the site position (3) and its orientation Rz(phi),
i.e. yaw phi with the skate's z axis vertical (axle horizontal, wheel upright).
A limb has 7 joints, so one redundant degree of freedom is left; it is spent
on staying close to the nominal skating pose.

Precisely, a solution is the local minimiser of |q - q_nominal|^2 subject to the
6 constraints f(q) = target. Because that is a well-defined point (not the end
of some iteration path), every mode below returns the same joint targets for
the same reference to solver tolerance, wherever it was warm-started from, and
neighbouring references give neighbouring solutions of one family. For this
robot the joint ranges are centred on the nominal pose, so the posture bias is
also the limit avoidance; joints are clipped to their ranges as well.

It is found by damped Newton on the optimality conditions, a square system of 7
equations: f(q) = target and g(q) = n(q).(q - q_nominal) = 0, n(q) the limb's
self-motion direction (null vector of the 6 x 7 Jacobian J). Each iteration

    dq = J# e + alpha n,   J# = J^T (J J^T + lambda^2 I)^-1,  lambda^2 = 0.1 |e|^2,
    alpha chosen so that grad g . dq = -g,

with grad g = n - D^T u, D = d/ds J(q + s n) (the constraints' curvature along
the self-motion, in closed form for a revolute chain) and u the posture term's
multipliers. Dropping D gives the textbook null-space posture step
(Gauss-Newton), which converged only linearly here (rate up to 0.3 at the
box edges: 18 iterations per control step to 1e-10 on a skating gait); with D
it is quadratic (4 iterations, 2 with the function mode's predictor). The Levenberg-Marquardt damping vanishes with the error,
so it guards steps far from the target but never biases the converged answer.
Steps are clamped to ``max_step`` rad.

Three modes share one interface, ``solve(refs (N, 4, 4)) -> (N, n_actuated)``
in ``robot.actuated_joint_names`` order:

- ``function``: solve every call, warm-started from each environment's last
  solution;
- ``table``: precomputed over the action lattice (nominal + integer multiples
  of eps inside a :class:`SkateBox`), swept outward from the nominal pose with
  warm starts from neighbours and cached on disk;
- ``cache``: the same lattice keys, filled on demand by the function solver.

Only the robot description is used (never a simulator). The per-limb forward
kinematics here is a specialisation of :class:`skatesim.kinematics.ForwardKinematics`
to the seven-joint chain root -> skate site, built from the same bodies.
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from skatesim.description import Robot, quat_to_matrix

__all__ = ["SkateKinematics", "SkateIK", "IKResult", "SkateBox", "SkateIKMode", "FunctionIK",
           "TableIK", "CacheIK", "make_ik", "build_table", "default_cache_dir",
           "nominal_skate_states", "skate_states_from_joints", "MODES"]

MODES = ("function", "table", "cache")
DIM_NAMES = ("x", "y", "z", "phi")
TABLE_FORMAT = 2  # bump when the solution definition changes (invalidates disk tables)
STALE_CHECK_POINTS = 32  # lattice points per skate re-solved when a table is loaded from disk
LATTICE_TOL = 1e-6  # in lattice units: how far off a multiple of eps a ref may be

log = logging.getLogger("skatesim.ik")


# ---------------------------------------------------------------------------
# Kinematics of the four skate chains
# ---------------------------------------------------------------------------

def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """np.cross for (..., 3) arrays, without its overhead (this runs in the IK loop)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _matvec(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    return (A @ v[..., None])[..., 0]


def _homogeneous(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.zeros(R.shape[:-2] + (4, 4))
    T[..., :3, :3], T[..., :3, 3], T[..., 3, 3] = R, p, 1.0
    return T


@dataclass(frozen=True)
class _ChainConsts:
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

    def take(self, idx: np.ndarray) -> "_ChainConsts":
        return _ChainConsts(self.base[idx], self.B0[idx], self.B1[idx], self.B2[idx],
                            self.axis[idx])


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
    fixed body transforms between hinges (see :class:`_ChainConsts`). Joint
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
        self.consts = _ChainConsts(*(np.array(c) for c in zip(*consts)))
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
        return np.asarray(q_actuated, dtype=float)[..., self.actuated_index]

    def actuated(self, q_limbs: np.ndarray) -> np.ndarray:
        """(..., n_skates, J) -> (..., n_actuated) in ``robot.actuated_joint_names``
        order; actuated joints off the skate chains hold their default position."""
        out = np.broadcast_to(self._default_actuated, q_limbs.shape[:-2] + (self.n_actuated,)).copy()
        out[..., self.actuated_index] = q_limbs
        return out

    # -- kinematics ----------------------------------------------------------
    def frames(self, q_limbs: np.ndarray, consts: _ChainConsts | None = None) -> np.ndarray:
        """Root-frame 4x4 transforms (..., J + 1, 4, 4): joint k's frame for
        k < J, then the skate site. ``consts`` must broadcast against the
        leading shape of q (default: all skates, so q is (..., n_skates, J))."""
        c = self.consts if consts is None else consts
        q = np.asarray(q_limbs, dtype=float)
        lead, J = q.shape[:-1], self.n_joints
        H = c.B0 + np.cos(q)[..., None, None] * c.B1 + np.sin(q)[..., None, None] * c.B2
        T = np.empty(lead + (J + 1, 4, 4))
        T[..., 0, :, :] = c.base
        for k in range(J):
            np.matmul(T[..., k, :, :], H[..., k, :, :], out=T[..., k + 1, :, :])
        return T

    def forward(self, q_limbs: np.ndarray, consts: _ChainConsts | None = None):
        """Site rotation (..., 3, 3) and position (..., 3) in the root frame."""
        T = self.frames(q_limbs, consts)[..., -1, :, :]
        return T[..., :3, :3], T[..., :3, 3]

    def jacobian(self, q_limbs: np.ndarray, consts: _ChainConsts | None = None,
                 parts: bool = False):
        """Site pose and the geometric Jacobian (..., 6, J): rows (v, omega)
        in the root frame, column k = (a_k x (p - o_k), a_k). With ``parts``
        also the joint axes a and the offsets d = p - o from the joint origins
        to the site (..., J, 3), in the root frame."""
        c = self.consts if consts is None else consts
        T = self.frames(q_limbs, consts)
        J = self.n_joints
        R, p = T[..., J, :3, :3], T[..., J, :3, 3]
        a = (T[..., :J, :3, :3] @ c.axis)[..., 0]  # (..., J, 3)
        d = p[..., None, :] - T[..., :J, :3, 3]
        Jm = np.empty(a.shape[:-2] + (6, J))
        ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
        dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
        Jm[..., 0, :] = ay * dz - az * dy
        Jm[..., 1, :] = az * dx - ax * dz
        Jm[..., 2, :] = ax * dy - ay * dx
        Jm[..., 3:, :] = np.swapaxes(a, -1, -2)
        if parts:
            return R, p, Jm, a, d
        return R, p, Jm

    def skate_states(self, q_limbs: np.ndarray) -> np.ndarray:
        """(..., n_skates, J) -> skate (x, y, z, phi), (..., n_skates, 4)."""
        R, p = self.forward(q_limbs)
        return np.concatenate([p, np.arctan2(R[..., 1, 0], R[..., 0, 0])[..., None]], axis=-1)


_KIN_CACHE: dict[int, tuple[Robot, SkateKinematics]] = {}


def _kinematics(robot: Robot) -> SkateKinematics:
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
    return _kinematics(robot).nominal_states.copy()


def skate_states_from_joints(robot: Robot, q_actuated: np.ndarray) -> np.ndarray:
    """Skate observations from actuated joint positions: (N, n_act) -> (N, n_skates, 4)."""
    kin = _kinematics(robot)
    q = np.asarray(q_actuated, dtype=float)
    if q.shape[-1:] != (kin.n_actuated,):
        raise ValueError(f"q_actuated must have shape (..., {kin.n_actuated}), got {q.shape}")
    return kin.skate_states(kin.limb_q(q))


# ---------------------------------------------------------------------------
# The batched solver
# ---------------------------------------------------------------------------

def _task_error(targets: np.ndarray, R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(..., 6): position error and the root-frame rotation vector taking the
    site frame R to the target frame Rz(phi) (log map of Rz(phi) R^T),
    written out entry by entry because it runs in the IK loop."""
    e = np.empty(p.shape[:-1] + (6,))
    e[..., :3] = targets[..., :3] - p
    c, s = np.cos(targets[..., 3]), np.sin(targets[..., 3])
    r = [[R[..., i, j] for j in range(3)] for i in range(3)]
    w0 = 0.5 * (r[1][2] - s * r[2][0] - c * r[2][1])
    w1 = 0.5 * (c * r[2][0] - s * r[2][1] - r[0][2])
    w2 = 0.5 * (s * (r[0][0] + r[1][1]) + c * (r[0][1] - r[1][0]))
    cos_t = 0.5 * (c * (r[0][0] + r[1][1]) + s * (r[1][0] - r[0][1]) + r[2][2] - 1.0)
    sin_t = np.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    scale = np.where(sin_t > 1e-12, np.arctan2(sin_t, cos_t) / np.maximum(sin_t, 1e-300), 1.0)
    e[..., 3], e[..., 4], e[..., 5] = w0 * scale, w1 * scale, w2 * scale
    return e


@dataclass
class IKResult:
    q: np.ndarray  # (..., J) joint solutions
    error: np.ndarray  # (...,) max abs task error (m, rad) at the iterate before the last step
    iterations: int
    converged: np.ndarray  # (...,) bool: the convergence test passed
    # (..., J, 4) d q / d (x, y, z, phi) at the solution (only if asked for)
    sensitivity: np.ndarray | None = None


class SkateIK:
    """Batched, stateless solver for any leading shape of skate targets.

    ``solve(targets (..., n_skates, 4), q0 (..., n_skates, J))`` runs damped
    Newton iterations on the optimality conditions (see the module docstring)
    from the warm start q0. It stops when every element's step is below
    ``tol`` (rad, max norm), or when the step, at the quadratic rate observed
    over the last two steps, predicts the next one ten times below ``tol``
    (so a converging solve is not charged an extra iteration just to see a
    step it can already bound); at most ``max_iters`` iterations.
    ``posture`` is the joint vector the redundancy is resolved toward
    (default: the robot's nominal pose); ``damping`` scales the
    Levenberg-Marquardt term lambda^2 = damping |e|^2.
    """

    def __init__(self, robot: Robot, tol: float = 1e-10, max_iters: int = 50,
                 max_step: float = 0.3, damping: float = 0.1,
                 posture: np.ndarray | None = None):
        self.kin = _kinematics(robot)
        self.robot = robot
        self.tol = float(tol)
        self.max_iters = int(max_iters)
        self.max_step = float(max_step)
        self.damping = float(damping)
        self.posture = self.kin.nominal_q if posture is None else np.asarray(posture, dtype=float)
        if self.posture.shape != self.kin.nominal_q.shape:
            raise ValueError(f"posture must have shape {self.kin.nominal_q.shape}")
        # self-motion direction of each chain at the posture (null vector of J)
        _, _, J = self.kin.jacobian(self.posture)
        if J.shape[-2] + 1 != J.shape[-1]:
            raise ValueError(f"SkateIK needs exactly one redundant joint per chain; "
                             f"chains have {J.shape[-1]} joints for 6 constraints")
        null = np.linalg.svd(J)[2][..., -1, :]
        big = np.take_along_axis(null, np.abs(null).argmax(-1)[..., None], -1)
        self.null = null * np.sign(big)  # a fixed sign: the same family for every limb
        # right-hand sides that give d q / d(x, y, z, phi): task rows 0, 1, 2 and 5
        self._unit = np.eye(6)[:, [0, 1, 2, 5]]

    def step(self, targets: np.ndarray, q: np.ndarray, consts: _ChainConsts,
             posture: np.ndarray, null: np.ndarray, lower: np.ndarray, upper: np.ndarray,
             sensitivity: bool = False):
        """One damped Newton step on the optimality conditions.

        Returns (new q, |dq|_inf, |e|_inf at q, d q / d(x, y, z, phi) or None).
        The conditions are f(q) = target (6) and g(q) = n(q).(q - posture) = 0,
        n(q) the self-motion direction; g's gradient is n - D^T u with
        D = d/ds J(q + s n) (the constraints' curvature along n, analytic for
        revolute chains) and u the posture term's multipliers.
        """
        R, p, J, a, d = self.kin.jacobian(q, consts, parts=True)
        e = _task_error(targets, R, p)
        y = q - posture
        JT = np.swapaxes(J, -1, -2)
        A = J @ JT
        A.reshape(A.shape[:-2] + (36,))[..., ::7] += self.damping * (e * e).sum(-1)[..., None]
        rhs = np.empty(e.shape + (7 if sensitivity else 3,))
        rhs[..., :2] = J @ np.stack(np.broadcast_arrays(null, y), axis=-1)
        rhs[..., 2] = e
        if sensitivity:
            rhs[..., 3:] = self._unit
        S = np.linalg.solve(A, rhs)
        X = JT @ S  # (..., J, 3 or 7)
        n = null - X[..., 0]  # self-motion direction at q (projection of the fixed one)
        u = S[..., 1]
        dq_task = X[..., 2]
        # D = d/ds J(q + s n), column k = (Dv_k, Dw_k): with omega_k, v_k the
        # angular velocity and origin velocity of joint k's frame along n,
        # Dw_k = omega_k x a_k and Dv_k = Dw_k x d_k - a_k x v_k, where
        # v_k = sum_{j<k} n_j Jv_j - omega_k x d_k (J n = 0 keeps the site still).
        w = a * n[..., None]
        omega = np.cumsum(w, axis=-2) - w
        Jvn = np.swapaxes(J[..., :3, :], -1, -2) * n[..., None]
        od, Dw = _cross(omega, np.stack([d, a]))
        vel = np.cumsum(Jvn, axis=-2) - Jvn - od
        Dv = _cross(np.stack([Dw, a]), np.stack([d, vel]))
        Dv = Dv[0] - Dv[1]
        m = n - (Dv * u[..., None, :3]).sum(-1) - (Dw * u[..., None, 3:]).sum(-1)
        mn = (m * n).sum(-1)
        nn = (n * n).sum(-1)
        flat = ~(mn > 0.25 * nn)  # posture barely curved along n: fall back to Gauss-Newton
        m = np.where(flat[..., None], n, m)
        mn = np.where(flat, nn, mn)
        g = (n * y).sum(-1)
        dq = dq_task + ((-g - (m * dq_task).sum(-1)) / mn)[..., None] * n
        sens = None
        if sensitivity:  # the same projection applied to unit task changes
            Xs = X[..., 3:]
            sens = Xs - n[..., None] * ((m[..., None] * Xs).sum(-2) / mn[..., None])[..., None, :]
        size = np.abs(dq).max(-1)
        dq *= np.minimum(1.0, self.max_step / np.maximum(size, 1e-300))[..., None]
        return np.clip(q + dq, lower, upper), size, np.abs(e).max(-1), sens

    def solve(self, targets: np.ndarray, q0: np.ndarray, skate_index: np.ndarray | None = None,
              tol: float | None = None, max_iters: int | None = None,
              sensitivity: bool = False) -> IKResult:
        """Targets (..., 4) and warm starts (..., J). Without ``skate_index``
        the last leading axis is the skate; with it (an int array of the leading
        shape) each element names its skate, which is how a subset is solved.
        With ``sensitivity`` the result carries d q / d target at the solution
        (from the last iteration), which a caller can use as a predictor."""
        tol = self.tol if tol is None else tol
        max_iters = self.max_iters if max_iters is None else max_iters
        kin = self.kin
        if skate_index is None:
            consts, posture, null, lo, hi = kin.consts, self.posture, self.null, kin.lower, kin.upper
        else:
            consts = kin.consts.take(skate_index)
            posture, null = self.posture[skate_index], self.null[skate_index]
            lo, hi = kin.lower[skate_index], kin.upper[skate_index]
        q = np.array(q0, dtype=float)
        lead = q.shape[:-1]
        size = prev = np.full(lead, np.inf)
        err = np.full(lead, np.inf)
        done = np.zeros(lead, dtype=bool)
        sens = None
        it = 0
        while it < max_iters:
            q, size, err, sens = self.step(targets, q, consts, posture, null, lo, hi, sensitivity)
            it += 1
            done = size < tol
            if it > 1:
                with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                    predicted = 10.0 * size ** 3 / prev ** 2
                done |= (size < 0.5 * prev) & (predicted < tol)
            if done.all():
                break
            prev = size
        return IKResult(q, err, it, done, sens)


# ---------------------------------------------------------------------------
# The action lattice
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class SkateBox:
    """Offsets (dx, dy, dz, dphi) around each skate's nominal state.

    The lattice is nominal + k * eps per dimension for the integers k with
    lo <= k eps <= hi; a dimension with lo == hi == 0 is fixed. The default is
    the straight-skating task box: x and z fixed, y in +-0.1 m, phi in +-0.3 rad.
    """

    lo: tuple[float, float, float, float] = (0.0, -0.1, 0.0, -0.3)
    hi: tuple[float, float, float, float] = (0.0, 0.1, 0.0, 0.3)
    eps: tuple[float, float, float, float] = (0.01, 0.01, 0.01, 0.01)

    def __post_init__(self):
        for f in ("lo", "hi", "eps"):
            v = np.asarray(getattr(self, f), dtype=float)
            if v.shape != (4,) or not np.all(np.isfinite(v)):
                raise ValueError(f"SkateBox.{f} = {getattr(self, f)!r} must be 4 finite numbers "
                                 f"(one per {DIM_NAMES})")
            object.__setattr__(self, f, tuple(float(a) for a in v))
        for d, n in enumerate(DIM_NAMES):
            if not self.lo[d] <= 0.0 <= self.hi[d]:
                raise ValueError(f"SkateBox: {n} range [{self.lo[d]}, {self.hi[d]}] "
                                 "must contain the nominal offset 0")
            if not self.eps[d] > 0:
                raise ValueError(f"SkateBox: eps_{n} = {self.eps[d]} must be positive")

    @classmethod
    def wide(cls, eps: float | Sequence[float] = 0.01) -> "SkateBox":
        """x, y, z +-0.1 m and phi +-0.3 rad."""
        return cls((-0.1, -0.1, -0.1, -0.3), (0.1, 0.1, 0.1, 0.3), _eps4(eps))

    def with_eps(self, eps: float | Sequence[float]) -> "SkateBox":
        return SkateBox(self.lo, self.hi, _eps4(eps))

    @property
    def k_lo(self) -> np.ndarray:
        return np.ceil(np.array(self.lo) / np.array(self.eps) - 1e-9).astype(int)

    @property
    def k_hi(self) -> np.ndarray:
        return np.floor(np.array(self.hi) / np.array(self.eps) + 1e-9).astype(int)

    @property
    def shape(self) -> tuple[int, int, int, int]:
        return tuple(int(n) for n in self.k_hi - self.k_lo + 1)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    def offsets(self) -> np.ndarray:
        """All lattice offsets, (*shape, 4)."""
        axes = [(np.arange(a, b + 1) * e) for a, b, e in zip(self.k_lo, self.k_hi, self.eps)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)


def _eps4(eps: float | Sequence[float]) -> tuple[float, float, float, float]:
    e = np.broadcast_to(np.asarray(eps, dtype=float), (4,))
    return tuple(float(a) for a in e)


def _check_refs(refs, n_skates: int, skate_names: Sequence[str]) -> np.ndarray:
    r = np.asarray(refs, dtype=float)
    if r.ndim != 3 or r.shape[1:] != (n_skates, 4) or r.shape[0] < 1:
        raise ValueError(f"refs must have shape (N, {n_skates}, 4) = per env, per skate "
                         f"(x, y, z, phi); got {r.shape}")
    bad = ~np.isfinite(r)
    if bad.any():
        n, s, d = np.argwhere(bad)[0]
        raise ValueError(f"skate '{skate_names[s]}' (env {n}): {DIM_NAMES[d]} = {r[n, s, d]} "
                         "is not finite")
    return r


# ---------------------------------------------------------------------------
# The three modes
# ---------------------------------------------------------------------------

class SkateIKMode:
    """Common interface: ``solve(refs (N, n_skates, 4)) -> (N, n_actuated)``."""

    mode: str = ""

    def __init__(self, robot: Robot, box: SkateBox):
        self.robot = robot
        self.box = box
        self.kin = _kinematics(robot)
        self.nominal = self.kin.nominal_states
        self.skate_names = list(robot.skate_sites)

    def solve(self, refs: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def lattice_index(self, refs: np.ndarray) -> np.ndarray:
        """Integer lattice coordinates (N, n_skates, 4) from 0 at the box's low
        corner; raises ValueError for a ref off the lattice or outside the box."""
        r = _check_refs(refs, self.kin.n_skates, self.skate_names)
        eps = np.array(self.box.eps)
        off = r - self.nominal
        k = np.rint(off / eps)
        bad = np.abs(off / eps - k) > LATTICE_TOL
        if bad.any():
            n, s, d = np.argwhere(bad)[0]
            raise ValueError(
                f"skate '{self.skate_names[s]}' (env {n}): {DIM_NAMES[d]} = {r[n, s, d]:.9g} is off "
                f"the action lattice: offset {off[n, s, d]:.9g} from nominal "
                f"{self.nominal[s, d]:.9g} is not a multiple of eps_{DIM_NAMES[d]} = {eps[d]}")
        out = (k < self.box.k_lo) | (k > self.box.k_hi)
        if out.any():
            n, s, d = np.argwhere(out)[0]
            raise ValueError(
                f"skate '{self.skate_names[s]}' (env {n}): {DIM_NAMES[d]} = {r[n, s, d]:.9g} is outside "
                f"the box: offset {off[n, s, d]:.9g} not in [{self.box.lo[d]}, {self.box.hi[d]}]")
        return k.astype(np.int64) - self.box.k_lo

    def _flat_index(self, k: np.ndarray) -> np.ndarray:
        """(N, S, 4) lattice coordinates -> (N, S) flat index into the per-skate grid."""
        return np.ravel_multi_index(tuple(np.moveaxis(k, -1, 0)), self.box.shape)


class FunctionIK(SkateIKMode):
    """Solve every call, warm-started from each environment's last solution.

    The warm start is a first-order predictor (continuation): the last
    solution plus its sensitivity d q / d ref times the change of reference,
    which is the first Newton step at the last solution without paying for its
    kinematics. Per-environment state starts at the nominal pose, and restarts
    there when the number of environments changes or on :meth:`reset`.
    """

    mode = "function"

    def __init__(self, robot: Robot, box: SkateBox | None = None, tol: float = 1e-9,
                 max_iters: int = 50, predictor: bool = True, **solver_kw):
        super().__init__(robot, box or SkateBox())
        self.solver = SkateIK(robot, tol=tol, max_iters=max_iters, **solver_kw)
        self.predictor = bool(predictor)
        self.q: np.ndarray | None = None  # (N, S, J) last solutions
        self._refs: np.ndarray | None = None  # (N, S, 4) their references
        self._sens: np.ndarray | None = None  # (N, S, J, 4) their sensitivities
        self.last: IKResult | None = None

    def reset(self, env_ids=None, q_actuated: np.ndarray | None = None) -> None:
        """Restart the warm start of some (default all) envs at the nominal pose
        or at given actuated joint positions (e.g. the robot's measured pose)."""
        if self.q is None:
            return
        ids = slice(None) if env_ids is None else np.asarray(env_ids)
        self.q[ids] = self.kin.nominal_q if q_actuated is None else self.kin.limb_q(q_actuated)
        self._sens[ids] = 0.0

    def _warm(self, n: int) -> np.ndarray:
        if self.q is None or self.q.shape[0] != n:
            self.set_state(np.tile(self.kin.nominal_q, (n, 1, 1)))
        return self.q

    def set_state(self, q_limbs: np.ndarray) -> None:
        """Warm starts (N, S, J) without a predictor (e.g. set by the cache mode)."""
        self.q = np.array(q_limbs, dtype=float)
        self._refs = np.zeros(self.q.shape[:-1] + (4,))
        self._sens = np.zeros(self.q.shape + (4,))

    def solve_limbs(self, refs: np.ndarray) -> np.ndarray:
        """Like :meth:`solve` but (N, S, J) per-skate joint vectors."""
        r = _check_refs(refs, self.kin.n_skates, self.skate_names)
        q0 = self._warm(r.shape[0])
        if self.predictor:
            q0 = np.clip(q0 + _matvec(self._sens, r - self._refs), self.kin.lower, self.kin.upper)
        res = self.solver.solve(r, q0, sensitivity=self.predictor)
        self.q, self._refs, self.last = res.q, r.copy(), res
        if self.predictor:
            self._sens = res.sensitivity
        return res.q.copy()

    def solve(self, refs: np.ndarray) -> np.ndarray:
        return self.kin.actuated(self.solve_limbs(refs))


def _describe_key(robot: Robot, box: SkateBox, solver: SkateIK) -> str:
    """What a table depends on: the whole description, the lattice, the solution definition."""
    return "\n".join([f"format={TABLE_FORMAT}", repr(robot), repr(box),
                      f"posture={solver.posture.tolist()!r}", f"tol={solver.tol!r}"])


def default_cache_dir() -> Path:
    """``$SKATESIM_CACHE/ik`` if set, else ``~/.cache/skatesim/ik``."""
    root = os.environ.get("SKATESIM_CACHE")
    return (Path(root) if root else Path.home() / ".cache" / "skatesim") / "ik"


def build_table(robot: Robot, box: SkateBox, solver: SkateIK | None = None) -> np.ndarray:
    """IK over the whole lattice, (n_skates, *box.shape, J).

    Sweeps outward from the nominal pose one lattice step at a time, one
    dimension after the other, each step a single batched solve warm-started
    from the already-solved neighbour one step closer to nominal: the table is
    one connected family by construction. Raises ValueError if any target
    cannot be reached to 1e-9 within the joint ranges.
    """
    solver = solver or SkateIK(robot, tol=1e-12, max_iters=200)
    kin = solver.kin
    S, J = kin.n_skates, kin.n_joints
    shape = box.shape
    centre = tuple(int(c) for c in -box.k_lo)
    offsets = box.offsets()  # (*shape, 4)
    # built as (*shape, S, J) so the skate axis lines up with the chain constants
    Q = np.full(shape + (S, J), np.nan)
    targets_all = offsets[..., None, :] + kin.nominal_states  # (*shape, S, 4)
    Q[centre] = solver.solve(targets_all[centre], kin.nominal_q).q
    done: list[int] = []
    order = sorted(range(4), key=lambda d: -shape[d])  # longest first: fewest sequential solves
    for d in order:
        for step in (1, -1):
            stop = shape[d] if step > 0 else -1
            for k in range(centre[d] + step, stop, step):
                dst, src = [], []
                for e in range(4):
                    if e == d:
                        dst.append(k), src.append(k - step)
                    elif e in done:
                        dst.append(slice(None)), src.append(slice(None))
                    else:
                        dst.append(centre[e]), src.append(centre[e])
                Q[tuple(dst)] = solver.solve(targets_all[tuple(dst)], Q[tuple(src)]).q
        done.append(d)
    # verify the finished table against its targets (FK of the solutions)
    R, p = kin.forward(Q)
    err = np.abs(_task_error(targets_all, R, p)).max(-1)
    worst = np.unravel_index(int(np.argmax(err)), err.shape)
    if not err[worst] < 1e-9:
        s = worst[-1]
        raise ValueError(f"IK table: skate '{robot.skate_sites[s]}' cannot reach offset "
                         f"{offsets[worst[:-1]]} (task error {err[worst]:.3g}) within its "
                         f"joint ranges; shrink the box {box}")
    return np.moveaxis(Q, -2, 0)


class TableIK(SkateIKMode):
    """Lookup in a table precomputed over the action lattice (built once, kept on disk)."""

    mode = "table"

    def __init__(self, robot: Robot, box: SkateBox | None = None,
                 cache_dir: str | os.PathLike | None = None, **solver_kw):
        super().__init__(robot, box or SkateBox())
        solver_kw.setdefault("tol", 1e-12)
        solver_kw.setdefault("max_iters", 200)
        solver = SkateIK(robot, **solver_kw)
        key = _describe_key(robot, self.box, solver)
        self.key = hashlib.sha256(key.encode()).hexdigest()[:20]
        self.cache_dir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
        self.path = self.cache_dir / f"ik_table_{robot.name}_{self.key}.npz"
        self.loaded_from_disk = False
        self.table = self._load()
        if self.table is not None and not self._solver_agrees(solver):
            # the key covers the description and settings, not the code: an IK whose
            # solution definition changed without a TABLE_FORMAT bump would otherwise
            # be served from an old table
            log.warning("IK table %s was not built by this IK (spot check of %d points per skate "
                        "moved them); rebuilding it", self.path, STALE_CHECK_POINTS)
            self.table, self.loaded_from_disk = None, False
        if self.table is None:
            self.table = build_table(robot, self.box, solver)
            self._save()
        self.table.setflags(write=False)
        S, J = self.kin.n_skates, self.kin.n_joints
        self._flat = self.table.reshape(S, -1, J)
        self._skate = np.arange(S)[None, :]

    def _load(self) -> np.ndarray | None:
        try:
            with np.load(self.path) as f:
                q, key = f["q"], str(f["key"])
        except (OSError, KeyError, ValueError):
            return None
        expect = (self.kin.n_skates,) + self.box.shape + (self.kin.n_joints,)
        if key != self.key or q.shape != expect or not np.all(np.isfinite(q)):
            return None
        self.loaded_from_disk = True
        return q

    def _solver_agrees(self, solver: SkateIK, tol: float = 1e-6) -> bool:
        """Seeded sample of lattice points: the current solver, started at the
        stored solutions, must leave them where they are (they solve its conditions)."""
        S, J = self.kin.n_skates, self.kin.n_joints
        flat = self.table.reshape(S, -1, J)
        rng = np.random.default_rng(0)
        idx = rng.integers(flat.shape[1], size=(STALE_CHECK_POINTS, S))
        q0 = flat[np.arange(S)[None, :], idx]  # (P, S, J)
        targets = self.box.offsets().reshape(-1, 4)[idx] + self.kin.nominal_states
        q = solver.solve(targets, q0, max_iters=20).q
        return bool(np.abs(q - q0).max() < tol)

    def _save(self) -> None:
        """Atomic write (temp file + rename), so concurrent builders never see half a table."""
        try:
            self.cache_dir.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=self.cache_dir, suffix=".tmp")
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, q=self.table, key=np.array(self.key),
                         box=np.array(json.dumps(self.box.__dict__)))
            os.chmod(tmp, 0o644)
            os.replace(tmp, self.path)
        except OSError:
            pass  # a read-only cache only costs a rebuild next time

    def solve_limbs(self, refs: np.ndarray) -> np.ndarray:
        flat = self._flat_index(self.lattice_index(refs))
        return self._flat[self._skate, flat]

    def solve(self, refs: np.ndarray) -> np.ndarray:
        return self.kin.actuated(self.solve_limbs(refs))


class CacheIK(SkateIKMode):
    """Lattice-keyed memo of the function solver, filled on demand.

    A miss is solved by the function solver (to ``tol``, default 1e-10: an
    entry is reused many times), warm-started from that environment's last
    solution, so stored entries are the same solutions a table holds. ``hits``, ``misses`` and ``hit_rate`` count
    skate lookups (N x n_skates per call).
    """

    mode = "cache"

    def __init__(self, robot: Robot, box: SkateBox | None = None, tol: float = 1e-10,
                 max_iters: int = 50, **solver_kw):
        super().__init__(robot, box or SkateBox())
        self.function = FunctionIK(robot, self.box, tol=tol, max_iters=max_iters, **solver_kw)
        S, J = self.kin.n_skates, self.kin.n_joints
        self._flat = np.zeros((S, self.box.size, J))
        self._filled = np.zeros((S, self.box.size), dtype=bool)
        self._skate = np.broadcast_to(np.arange(S)[None, :], (1, S))
        self.hits = 0
        self.misses = 0

    @property
    def lookups(self) -> int:
        return self.hits + self.misses

    @property
    def hit_rate(self) -> float:
        return self.hits / self.lookups if self.lookups else 0.0

    @property
    def filled(self) -> int:
        return int(self._filled.sum())

    def reset_stats(self) -> None:
        self.hits = self.misses = 0

    def reset(self, env_ids=None, q_actuated: np.ndarray | None = None) -> None:
        self.function.reset(env_ids, q_actuated)

    def solve_limbs(self, refs: np.ndarray) -> np.ndarray:
        r = np.asarray(refs, dtype=float)
        flat = self._flat_index(self.lattice_index(r))
        n = r.shape[0]
        skate = np.broadcast_to(self._skate, (n, self.kin.n_skates))
        hit = self._filled[skate, flat]
        warm = self.function._warm(n)
        out = self._flat[skate, flat]
        miss = ~hit
        n_miss = int(miss.sum())
        if n_miss:
            res = self.function.solver.solve(r[miss], warm[miss], skate_index=skate[miss])
            out[miss] = res.q
            self._flat[skate[miss], flat[miss]] = res.q
            self._filled[skate[miss], flat[miss]] = True
        self.function.set_state(out)
        self.hits += hit.size - n_miss
        self.misses += n_miss
        return out

    def solve(self, refs: np.ndarray) -> np.ndarray:
        return self.kin.actuated(self.solve_limbs(refs))


def make_ik(robot: Robot, mode: str = "function", box: SkateBox | None = None,
            eps: float | Sequence[float] | None = None,
            cache_dir: str | os.PathLike | None = None, **solver_kw) -> SkateIKMode:
    """One interface for the three modes; ``eps`` (a number or one per
    (x, y, z, phi)) overrides the box's lattice step; ``cache_dir`` is where
    the table mode keeps its tables (default :func:`default_cache_dir`)."""
    if mode not in MODES:
        raise ValueError(f"unknown IK mode '{mode}'; choose one of {MODES}")
    box = box or SkateBox()
    if eps is not None:
        box = box.with_eps(eps)
    if mode == "function":
        return FunctionIK(robot, box, **solver_kw)
    if mode == "table":
        return TableIK(robot, box, cache_dir=cache_dir, **solver_kw)
    return CacheIK(robot, box, **solver_kw)
