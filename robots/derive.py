"""What one of the full robot's limbs looks like at its skate, from the description alone.

The simple system (``robots/simple.py``) replaces each RoboSimian limb by a slide/yaw
servo. For that servo to stand in for the limb, its gains, limits and moved mass should be
the limb's as seen at the skate (the wheel centre, the IK's target) in the nominal skating
pose. With the torso held, J the limb's 6 x 7 geometric Jacobian at the skate site (rows
v, omega in the body frame), K and D the joint servos' kp and kd, M the limb's joint-space
mass matrix (armature included) and tau_max, v_max the servo limits, per task axis a
(x, y, z, and phi as the body-frame z rotation):

- stiffness 1 / (a^T J K^-1 J^T a): the deflection per unit force along a when the other
  five directions are left to the limb (a force pushes the wheel, nothing holds it elsewhere);
- damping 1 / (a^T J D^-1 J^T a), the same with the servos' kd;
- reflected mass 1 / (a^T J M^-1 J^T a), the mass a force along a accelerates;
- speed min_i v_max_i / |(J^+ a)_i|: the IK's solution moves by J^+ (the minimum-norm
  inverse: at the nominal pose the posture bias has zero gradient) and the backends slew
  every joint reference at v_max, so the joint with the largest share sets the pace;
- force min_i tau_max_i / |(J^T a)_i|: the force along a at which the first joint's servo
  saturates (before gravity takes its share).

Jacobians and the mass matrix come from :class:`skatesim.kinematics.ForwardKinematics` by
central differences (h = 1e-6 rad; the results agree with the analytic chain Jacobian of
``skatesim.ik`` to 1e-8), so this module needs nothing above the robots layer.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skatesim.description import Robot
from skatesim.kinematics import ForwardKinematics
from skatesim.robots import robosimian as rs
from skatesim.robots.simple import SimpleParams

AXES = ("x", "y", "z", "phi")
_ROWS = {"x": 0, "y": 1, "z": 2, "phi": 5}  # task axis -> row of the (v, omega) Jacobian
_H = 1e-6


@dataclass(frozen=True)
class SkateAxis:
    """One task axis of one limb at its skate (SI units: N/m, N s/m, kg, m/s, N; rad for phi)."""
    stiffness: float
    damping: float
    reflected_mass: float
    speed: float
    force: float


@dataclass(frozen=True)
class LimbAtSkate:
    """A limb's task-space servo properties per axis, and its mass, at the nominal pose."""
    limb: str
    axes: dict[str, SkateAxis]
    limb_mass: float  # every body of the limb, wheel included (kg)
    coupling: np.ndarray  # (4, 4) compliance J K^-1 J^T on (x, y, z, phi), for the record


def _vee(W: np.ndarray) -> np.ndarray:
    return 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])


def _limb_bodies(robot: Robot, limb: str) -> list:
    return [b for b in robot.bodies if b.name.startswith(limb + "_")]


def limb_jacobians(robot: Robot, limb: str, q: np.ndarray | None = None):
    """(J_site (6, 7), {body: (J_com (3, 7), J_omega (3, 7), R, inertial)}, joint columns) by
    central differences of forward kinematics, at ``q`` (default: the nominal pose)."""
    fk = ForwardKinematics(robot)
    q0 = robot.default_joint_vector() if q is None else np.asarray(q, dtype=float)
    cols = [robot.joint_names.index(a.joint) for a in robot.actuators if a.joint.startswith(limb + "_")]
    site = f"{limb}_skate"
    bodies = [b for b in _limb_bodies(robot, limb) if b.inertial is not None]

    def pose(qv):
        bp = fk.bodies(qv)
        Rs, ps = fk.site(qv, site, bp)
        return Rs, ps, {b.name: (bp[b.name][0], bp[b.name][1] + bp[b.name][0] @ np.array(b.inertial.com))
                        for b in bodies}

    R0, _, b0 = pose(q0)
    J = np.zeros((6, len(cols)))
    Jb = {b.name: (np.zeros((3, len(cols))), np.zeros((3, len(cols))), b0[b.name][0], b.inertial) for b in bodies}
    for k, c in enumerate(cols):
        dq = np.zeros_like(q0)
        dq[c] = _H
        Rp, pp, bp = pose(q0 + dq)
        Rm, pm, bm = pose(q0 - dq)
        J[:3, k] = (pp - pm) / (2 * _H)
        J[3:, k] = _vee((Rp - Rm) / (2 * _H) @ R0.T)
        for name, (Jv, Jw, R, _) in Jb.items():
            Jv[:, k] = (bp[name][1] - bm[name][1]) / (2 * _H)
            Jw[:, k] = _vee((bp[name][0] - bm[name][0]) / (2 * _H) @ R.T)
    return J, Jb, cols


def limb_mass_matrix(robot: Robot, limb: str, q: np.ndarray | None = None) -> np.ndarray:
    """The limb's joint-space mass matrix (7, 7) with the torso held, armature on the diagonal."""
    _, Jb, cols = limb_jacobians(robot, limb, q)
    M = np.zeros((len(cols), len(cols)))
    for Jv, Jw, R, inertial in Jb.values():
        I = R @ inertial.matrix @ R.T
        M += inertial.mass * Jv.T @ Jv + Jw.T @ I @ Jw
    armature = {j.name: j.armature for j in robot.joints}
    names = [robot.joint_names[c] for c in cols]
    return M + np.diag([armature[n] for n in names])


def limb_at_skate(robot: Robot, limb: str) -> LimbAtSkate:
    """The task-space stiffness, damping, reflected mass, speed and force of ``limb``'s
    servos at its skate in the nominal pose (see the module docstring for each formula)."""
    J, _, cols = limb_jacobians(robot, limb)
    act = {a.joint: a for a in robot.actuators}
    servo = [act[robot.joint_names[c]] for c in cols]
    kp = np.array([a.kp for a in servo])
    kd = np.array([a.kd for a in servo])
    tau = np.array([a.torque_limit for a in servo])
    vmax = np.array([a.velocity_limit for a in servo])
    M = limb_mass_matrix(robot, limb)
    C = J @ np.diag(1 / kp) @ J.T
    Cd = J @ np.diag(1 / kd) @ J.T
    A = J @ np.linalg.solve(M, J.T)
    Jp = np.linalg.pinv(J)
    axes = {}
    for name, r in _ROWS.items():
        e = np.zeros(6)
        e[r] = 1.0
        axes[name] = SkateAxis(
            stiffness=float(1 / C[r, r]), damping=float(1 / Cd[r, r]), reflected_mass=float(1 / A[r, r]),
            speed=float(np.min(vmax / np.maximum(np.abs(Jp @ e), 1e-12))),
            force=float(np.min(tau / np.maximum(np.abs(J.T @ e), 1e-12))))
    rows = list(_ROWS.values())
    mass = sum(b.inertial.mass for b in _limb_bodies(robot, limb) if b.inertial is not None)
    return LimbAtSkate(limb, axes, float(mass), C[np.ix_(rows, rows)])


def skate_servo_table(robot: Robot) -> dict[str, LimbAtSkate]:
    """:func:`limb_at_skate` for every skate of ``robot`` (limb names are the skate sites'
    prefixes), keyed by limb."""
    return {s[:-len("_skate")]: limb_at_skate(robot, s[:-len("_skate")]) for s in robot.skate_sites}


# The slides' kd is kept below this: the explicit PD law at the 2 ms step diverged at
# kd = 1000 on the stiff model (robots/simple.py); every derived kd is far under it.
KD_MAX = 400.0
PUSH_AXIS = "y"  # the axis whose reflected mass the skate base gets (the straight task's push)


def derived_simple_params(full: Robot):
    """The simple system's servos and masses from the full robot's description (the mean over
    its limbs of :func:`limb_at_skate`): per slide axis kp = the limb's stiffness, kd = its
    damping (capped at KD_MAX), force limit = the force at which its first joint saturates,
    velocity limit = its speed under the joint rate limits; the yaw servo likewise on phi.
    The skate base (both links and the wheel) weighs the limb's reflected mass along
    PUSH_AXIS, the yaw link's inertia about its hinge makes up the reflected phi inertia, and
    the rest of each limb's mass is a point mass on the torso at that limb's centre of mass
    in the nominal pose, so the total mass and its centre stay the full robot's."""
    table = skate_servo_table(full)

    def mean(axis: str, f: str) -> float:
        return float(np.mean([getattr(t.axes[axis], f) for t in table.values()]))

    def servo(axis: str) -> dict:
        return dict(kp=mean(axis, "stiffness"), kd=min(mean(axis, "damping"), KD_MAX),
                    torque_limit=mean(axis, "force"), velocity_limit=mean(axis, "speed"))

    moved = mean(PUSH_AXIS, "reflected_mass")
    wheel = rs.WHEEL.mass
    if moved <= wheel:
        raise ValueError(f"derived_simple_params: reflected mass {moved:.3f} kg along {PUSH_AXIS} "
                         f"is not more than the wheel's {wheel:.3f} kg")
    link = (moved - wheel) / 2
    izz = max(mean("phi", "reflected_mass") - rs.WHEEL.inertia[0], 1e-4)
    fk = ForwardKinematics(full)
    poses = fk.bodies(full.default_joint_vector())
    torso_masses = []
    for limb, t in table.items():
        parts = [(b.inertial.mass, poses[b.name][1] + poses[b.name][0] @ np.array(b.inertial.com))
                 for b in _limb_bodies(full, limb) if b.inertial is not None]
        com = sum(m * c for m, c in parts) / sum(m for m, _ in parts)
        torso_masses.append((t.limb_mass - moved, tuple(float(c) for c in com)))
    return SimpleParams(slides=(servo("x"), servo("y"), servo("z")), yaw=servo("phi"),
                        upper_mass=link, lower_mass=link, lower_izz=izz, torso_masses=tuple(torso_masses))
