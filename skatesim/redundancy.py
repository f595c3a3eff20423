"""The self-motion of a seven-joint limb, and what it allows between two targets.

A skate target fixes 6 of a limb's 7 joints' freedoms; the solutions form a
curve in joint space (the self-motion). The IK (skatesim.ik) picks one point
of it, the one nearest the nominal pose. This module traces the whole curve
(within the joint limits) so that a claim about *any* IK can be checked: the
smallest per-joint change between solutions of two neighbouring targets is

    min over q1 on curve(t1), q2 on curve(t2) of max_j |q1_j - q2_j|,

a lower bound on the lattice step every IK of that solution family must take.
"""
from __future__ import annotations

import numpy as np

from skatesim.description import Robot
from skatesim.ik import chain_kinematics, task_error


def _project(kin, consts, q, target, iters: int = 30, tol: float = 1e-12):
    """Newton (minimum-norm) back onto f(q) = target."""
    for _ in range(iters):
        R, p, J = kin.jacobian(q[None], consts)
        e = task_error(target[None], R, p)[0]
        if np.abs(e).max() < tol:
            return q, float(np.abs(e).max())
        q = q + np.linalg.lstsq(J[0], e, rcond=None)[0]
    return q, float(np.abs(e).max())


def self_motion_curve(robot: Robot, skate: int, target, q_start, step: float = 1e-3,
                      max_points: int = 20000) -> np.ndarray:
    """Joint solutions for one skate's target (x, y, z, phi in the body frame),
    traced from the solution ``q_start`` both ways along the self-motion, every
    ``step`` rad (max-norm), until a joint limit or the curve closes.
    Returns (M, 7), every row reaching the target to 1e-9."""
    kin = chain_kinematics(robot)
    consts = kin.consts.take(np.array([skate]))
    lo, hi = kin.lower[skate], kin.upper[skate]
    target = np.asarray(target, dtype=float)
    q0, err = _project(kin, consts, np.asarray(q_start, dtype=float), target)
    if err > 1e-9:
        raise ValueError(f"q_start does not reach the target (error {err:.2e})")
    points = [q0]
    for sign in (1.0, -1.0):
        q, prev = q0.copy(), None
        for k in range(max_points // 2):
            _, _, J = kin.jacobian(q[None], consts)
            n = np.linalg.svd(J[0])[2][-1]
            n = n * (sign * np.sign(n[np.abs(n).argmax()]) if prev is None else np.sign(n @ prev))
            prev = n
            q, err = _project(kin, consts, q + step * n / np.abs(n).max(), target)
            if err > 1e-9:
                raise RuntimeError(f"self-motion trace lost the target (error {err:.2e}) near {q}")
            if np.any(q < lo) or np.any(q > hi):
                break
            if k > 10 and np.abs(q - q0).max() < step / 2:
                break  # a closed loop
            points.append(q.copy())
    return np.array(points)


def smallest_step(robot: Robot, skate: int, target_a, q_a, target_b, q_b, step: float = 1e-3) -> float:
    """A lower bound on max_j |q_a_j - q_b_j| over all solutions of the two
    targets on the self-motion curves through ``q_a`` and ``q_b``: the sampled
    minimum less ``step`` (no point of a curve is farther than step / 2 from a
    sample, on either curve)."""
    ca = self_motion_curve(robot, skate, target_a, q_a, step)
    cb = self_motion_curve(robot, skate, target_b, q_b, step)
    best = np.inf
    for chunk in np.array_split(ca, max(1, len(ca) // 500)):
        best = min(best, float(np.abs(chunk[:, None, :] - cb[None]).max(-1).min()))
    return best - step


def radial_solution(robot: Robot, skate: int, offset, q_nominal, substeps: int = 60) -> np.ndarray:
    """Another redundancy resolution, for comparison with skatesim.ik's: walk the
    straight segment from the nominal skate target to ``nominal + offset`` in
    ``substeps`` equal steps, each a minimum-norm Newton projection from the
    previous solution (resolved rate: no self-motion is added on the way).
    A function of the target alone, so it could fill a table; it does not
    resolve toward the nominal pose, it drifts from it as little as each step
    allows. ``q_nominal``: the limb's solution at the nominal target (offset 0).
    Returns the limb's 7 joints, reaching the target to 1e-9."""
    if not (isinstance(substeps, int) and substeps >= 1):
        raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
    kin = chain_kinematics(robot)
    consts = kin.consts.take(np.array([skate]))
    start = kin.nominal_states[skate]
    q = np.asarray(q_nominal, dtype=float)
    offset = np.asarray(offset, dtype=float)
    for k in range(1, substeps + 1):
        q, err = _project(kin, consts, q, start + offset * k / substeps)
    if err > 1e-9:
        raise RuntimeError(f"radial walk lost the target (error {err:.2e}) at offset {offset}")
    return q
