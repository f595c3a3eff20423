"""The batched skate IK solver: damped Newton on the optimality conditions.

A solution is the local minimiser of |q - posture|^2 subject to the 6 skate
constraints f(q) = target; see the package docstring (:mod:`skatesim.ik`) for
the iteration and why it converges quadratically.

``SkateIK.step`` and ``SkateIK.solve`` run in the array namespace of their inputs
(``skatesim/arrays.py``): numpy arrays, or torch tensors that stay on their device
(float64, as numpy; the solver's constants reach the device once, via ``xp.const``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skatesim.arrays import array_namespace, is_tensor
from skatesim.description import Robot
from skatesim.ik.chain import ChainConsts, _cross, chain_kinematics, task_error


@dataclass
class IKResult:
    """What :meth:`SkateIK.solve` returns: solutions, errors, convergence, optional sensitivity."""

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
        self.kin = chain_kinematics(robot)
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

    def step(self, targets: np.ndarray, q: np.ndarray, consts: ChainConsts,
             posture: np.ndarray, null: np.ndarray, lower: np.ndarray, upper: np.ndarray,
             sensitivity: bool = False):
        """One damped Newton step on the optimality conditions.

        Returns (new q, |dq|_inf, |e|_inf at q, d q / d(x, y, z, phi) or None).
        The conditions are f(q) = target (6) and g(q) = n(q).(q - posture) = 0,
        n(q) the self-motion direction; g's gradient is n - D^T u with
        D = d/ds J(q + s n) (the constraints' curvature along n, analytic for
        revolute chains) and u the posture term's multipliers.
        """
        xp = array_namespace(q)
        R, p, J, a, d = self.kin.jacobian(q, consts, parts=True)
        e = task_error(targets, R, p)
        y = q - posture
        JT = xp.swapaxes(J, -1, -2)
        A = J @ JT  # a fresh contiguous array, so the flat view below writes its diagonal
        A.reshape(A.shape[:-2] + (36,))[..., ::7] += self.damping * (e * e).sum(-1)[..., None]
        rhs = xp.empty(e.shape + (7 if sensitivity else 3,))
        rhs[..., :2] = J @ xp.stack(xp.broadcast_arrays(null, y), axis=-1)
        rhs[..., 2] = e
        if sensitivity:
            rhs[..., 3:] = xp.const(self._unit)
        S = xp.linalg.solve(A, rhs)
        X = JT @ S  # (..., J, 3 or 7)
        n = null - X[..., 0]  # self-motion direction at q (projection of the fixed one)
        u = S[..., 1]
        dq_task = X[..., 2]
        # D = d/ds J(q + s n), column k = (Dv_k, Dw_k): with omega_k, v_k the
        # angular velocity and origin velocity of joint k's frame along n,
        # Dw_k = omega_k x a_k and Dv_k = Dw_k x d_k - a_k x v_k, where
        # v_k = sum_{j<k} n_j Jv_j - omega_k x d_k (J n = 0 keeps the site still).
        w = a * n[..., None]
        omega = xp.cumsum(w, axis=-2) - w
        Jvn = xp.swapaxes(J[..., :3, :], -1, -2) * n[..., None]
        od, Dw = _cross(omega, xp.stack([d, a]))
        vel = xp.cumsum(Jvn, axis=-2) - Jvn - od
        Dv = _cross(xp.stack([Dw, a]), xp.stack([d, vel]))
        Dv = Dv[0] - Dv[1]
        m = n - (Dv * u[..., None, :3]).sum(-1) - (Dw * u[..., None, 3:]).sum(-1)
        mn = (m * n).sum(-1)
        nn = (n * n).sum(-1)
        flat = ~(mn > 0.25 * nn)  # posture barely curved along n: fall back to Gauss-Newton
        m = xp.where(flat[..., None], n, m)
        mn = xp.where(flat, nn, mn)
        g = (n * y).sum(-1)
        dq = dq_task + ((-g - (m * dq_task).sum(-1)) / mn)[..., None] * n
        sens = None
        if sensitivity:  # the same projection applied to unit task changes
            Xs = X[..., 3:]
            sens = Xs - n[..., None] * ((m[..., None] * Xs).sum(-2) / mn[..., None])[..., None, :]
        size = xp.amax(xp.abs(dq), axis=-1)
        dq *= xp.minimum(1.0, self.max_step / xp.maximum(size, 1e-300))[..., None]
        return xp.clip(q + dq, lower, upper), size, xp.amax(xp.abs(e), axis=-1), sens

    def solve(self, targets: np.ndarray, q0: np.ndarray, skate_index: np.ndarray | None = None,
              tol: float | None = None, max_iters: int | None = None,
              sensitivity: bool = False) -> IKResult:
        """Targets (..., 4) and warm starts (..., J). Without ``skate_index``
        the last leading axis is the skate; with it (an int array of the leading
        shape) each element names its skate, which is how a subset is solved.
        With ``sensitivity`` the result carries d q / d target at the solution
        (from the last iteration), which a caller can use as a predictor.

        numpy arrays, or torch tensors (if either targets or q0 is one): the
        iteration then runs on their device, and the result holds tensors there."""
        tol = self.tol if tol is None else tol
        max_iters = self.max_iters if max_iters is None else max_iters
        kin = self.kin
        xp = array_namespace(targets if is_tensor(targets) else q0)
        if not xp.is_numpy:  # both on the device, float64 as the numpy path's arithmetic
            targets = xp.asarray(targets, dtype=xp.float64)
        consts = kin.consts.on(xp)
        posture, null, lo, hi = (xp.const(c) for c in (self.posture, self.null, kin.lower, kin.upper))
        if skate_index is not None:
            idx = skate_index if xp.is_numpy else xp.asarray(skate_index)
            consts = consts.take(idx)
            posture, null, lo, hi = posture[idx], null[idx], lo[idx], hi[idx]
        q = xp.array(q0, dtype=xp.float64)
        lead = q.shape[:-1]
        size = prev = xp.full(lead, np.inf)
        err = xp.full(lead, np.inf)
        done = xp.zeros(lead, dtype=bool)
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
