"""The full RoboSimian: torso + 4 limbs x 7 position-servoed joints + passive wheels.

Numbers from the public Project Chrono model (see shared/reference/robosimian.md);
the description is written here from those numbers. The URDF's torso frame has z
pointing down (base_to_torso rpy = (pi, 0, 0)); this description uses a z-up body
frame, so every torso-frame quantity is mapped by Rx(pi): (x, y, z) -> (x, -y, -z).

Choices where nothing public exists (kept here, in one place):
- Servo gains, torque limits: see SERVO_* below. The joints are 160:1 geared
  position servos; the URDF's limits are placeholders. Gains are chosen so the
  explicit PD law is stable at the default 2 ms physics step.
- Armature (reflected rotor inertia) 0.2 kg m^2 on every limb joint. The public
  model has none, but a 160:1 gear multiplies a rotor's inertia by 25,600, so
  0.2 kg m^2 is a rotor of 8e-6 kg m^2. Without it the limb has a mode of
  0.016 kg m^2 (joints 5 and 7 counter-rotating, their axes nearly parallel in
  the skating pose) and any useful servo damping is explicitly unstable at 2 ms
  (measured: kd = 20 already diverges).
- Joint velocity limit 1 rad/s per joint, as the paper states (Hebert15).
- The force-torque adapter (0.253735 kg) and sensor (0.195418 kg) are fixed to
  the last roll link; their centres of mass, not given, are put at the joint7
  origin.
- Link collision shapes: capsules of radius 0.055 m along each roll link and
  the wheel mount; the wheel collides as a sphere of its radius 0.12 m (an
  upright thin wheel touches flat ground at its lowest rim point, which is
  where the sphere touches too; spheres are the robust shape on height fields
  in both engines). Its inertia is the real wheel's.
- Joint ranges +-2 pi as in the URDF, except that each joint is bounded to
  +-pi/2 about the nominal pose, a box the skating motions never leave.
"""
from __future__ import annotations

import math

import numpy as np

from skatesim.description import Actuator, Body, Geom, Inertial, Joint, Robot, Site
from skatesim.kinematics import ForwardKinematics
from skatesim.rotations import quat_from_matrix, quat_from_rpy, quat_mul

PI = math.pi
FLIP = (0.0, 1.0, 0.0, 0.0)  # quaternion of Rx(pi): URDF torso frame -> z-up body frame
FLIP_R = np.diag([1.0, -1.0, -1.0])

TORSO_MASS = 46.658335
TORSO_COM_URDF = (0.040288, -0.001937, -0.073574)
TORSO_INERTIA_URDF = (1.272134, 2.568776, 3.086984, 0.008890, -0.139427, 0.000325)

# limb mounts in the URDF torso frame: name, position, rpy
LIMB_MOUNTS = (
    ("fr", (0.29326, 0.20940, 0.03650), (0.0, -PI / 2, -0.26180)),  # limb1, skate 1
    ("rr", (-0.29326, 0.20940, 0.03650), (0.0, -PI / 2, 0.26180)),  # limb2, skate 2
    ("rl", (-0.29326, -0.20940, 0.03650), (0.0, -PI / 2, 2.87979)),  # limb3, skate 3
    ("fl", (0.29326, -0.20940, 0.03650), (0.0, -PI / 2, 3.40339)),  # limb4, skate 4
)
LIMB_NAMES = tuple(m[0] for m in LIMB_MOUNTS)

PITCH_LINK = Inertial(0.42877, (-0.050402, 0.012816, 0.0),
                      (0.000670, 0.000955, 0.000726, 0.000062, 0.0, 0.0))
ROLL_LINK = Inertial(4.07854, (0.066970, -0.090099, -0.000084),
                     (0.010580, 0.025014, 0.031182, -0.008765, 0.0, 0.0))
WHEEL_MOUNT = Inertial(3.1775, (-0.005260, 0.042308, 0.000088),
                       (0.010977, 0.005330, 0.011405, 0.000702, 0.0, 0.0))
WHEEL = Inertial(1.499326, (0.0, 0.0, 0.0), (0.006378, 0.006377, 0.009155, 0.0, 0.0, 0.0))
WHEEL_RADIUS = 0.12
FT_MASSES = (0.253735, 0.195418)  # adapter + sensor, fixed to the last roll link
LINK_RADIUS = 0.055
ROLL_OFFSET = (0.2865, -0.117, 0.0)
WRIST_OFFSET = (0.1925, -0.117, 0.0)
WHEEL_OFFSET = (0.12024, 0.172, 0.0)

NOMINAL_LIMB13 = (0.261799, 1.570796, -0.523599, -1.570796, 1.570796, -0.523599, 1.570796)

# Servo law parameters (see module docstring). Joints 1-6 carry the body's
# weight; joint 7 (the skate yaw) drives only the wheel mount and wheel.
SERVO_PROXIMAL = dict(kp=6000.0, kd=60.0, torque_limit=600.0, velocity_limit=1.0)
SERVO_WRIST = dict(kp=2000.0, kd=30.0, torque_limit=200.0, velocity_limit=1.0)
ARMATURE = 0.2
WHEEL_DAMPING = 0.0


def _combine(base: Inertial, masses_at: list[tuple[float, tuple]]) -> Inertial:
    """Add point masses to an inertial (parallel-axis theorem)."""
    m = base.mass + sum(mm for mm, _ in masses_at)
    com = (base.mass * np.array(base.com) + sum(mm * np.array(p) for mm, p in masses_at)) / m
    def shifted(mass, I, c):
        d = np.array(c) - com
        return I + mass * (d @ d * np.eye(3) - np.outer(d, d))
    I = shifted(base.mass, base.matrix, base.com)
    for mm, p in masses_at:
        I = I + shifted(mm, np.zeros((3, 3)), p)
    return Inertial(m, tuple(com), (I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]))


def _capsule_along(vec, radius=LINK_RADIUS, name=""):
    """A capsule from the frame origin to ``vec``."""
    v = np.array(vec, dtype=float)
    L = float(np.linalg.norm(v))
    z = v / L
    # quaternion rotating +z onto z
    axis = np.cross([0.0, 0.0, 1.0], z)
    s = np.linalg.norm(axis)
    ang = math.atan2(s, z[2])
    axis = axis / s if s > 1e-12 else np.array([1.0, 0.0, 0.0])
    q = (math.cos(ang / 2), *(axis * math.sin(ang / 2)))
    return Geom("capsule", (radius, L / 2), tuple(v / 2), q, name=name)


def torso_body(name: str = "torso") -> Body:
    """The torso in the z-up body frame; shared with the simple system."""
    com = tuple(FLIP_R @ np.array(TORSO_COM_URDF))
    I = FLIP_R @ Inertial.matrix_of(TORSO_INERTIA_URDF) @ FLIP_R.T
    inertial = Inertial(TORSO_MASS, com, (I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]))
    geoms = [
        Geom("box", (0.257 / 2, 0.50 / 2, 0.238 / 2), name="torso_centre"),
        Geom("box", (0.93 / 2, 0.23 / 2, 0.238 / 2), name="torso_spine"),
    ]
    for sx in (1, -1):
        for sy in (1, -1):
            geoms.append(Geom("box", (0.36257 / 2, 0.23 / 2, 0.238 / 2),
                              (sx * 0.25393, sy * 0.075769, 0.0),
                              quat_from_rpy(0, 0, sx * sy * 0.38153),
                              name=f"torso_corner_{'f' if sx > 0 else 'r'}{'l' if sy > 0 else 'r'}"))
    return Body(name, None, inertial, geoms=tuple(geoms))


def _limb_bodies(limb: str, mount_pos, mount_rpy) -> list[Body]:
    p = limb
    mpos = tuple(FLIP_R @ np.array(mount_pos))
    mquat = quat_mul(FLIP, quat_from_rpy(*mount_rpy))
    ax_x, ax_my = (1.0, 0.0, 0.0), (0.0, -1.0, 0.0)
    lim = (-2 * PI, 2 * PI)

    def J(i, axis):
        return (Joint(f"{p}_j{i}", "hinge", axis, lim, 0.0, ARMATURE),)

    last_roll = _combine(ROLL_LINK, [(FT_MASSES[0], WRIST_OFFSET), (FT_MASSES[1], WRIST_OFFSET)])
    wheel_site_quat = (1.0, 0.0, 0.0, 0.0)  # replaced below once FK is known
    return [
        # the mount is rigid to the torso: a massless frame with the shoulder stub
        Body(f"{p}_mount", "torso", None, mpos, mquat,
             geoms=(_capsule_along((0.17203, 0, 0), name=f"{p}_mount"),)),
        Body(f"{p}_link1", f"{p}_mount", PITCH_LINK, (0.17203, 0, 0), quat_from_rpy(PI, 0, 0), J(1, ax_x)),
        Body(f"{p}_link2", f"{p}_link1", ROLL_LINK, joints=J(2, ax_my),
             geoms=(_capsule_along(ROLL_OFFSET, name=f"{p}_link2"),)),
        Body(f"{p}_link3", f"{p}_link2", PITCH_LINK, ROLL_OFFSET, joints=J(3, ax_x)),
        Body(f"{p}_link4", f"{p}_link3", ROLL_LINK, joints=J(4, ax_my),
             geoms=(_capsule_along(ROLL_OFFSET, name=f"{p}_link4"),)),
        Body(f"{p}_link5", f"{p}_link4", PITCH_LINK, ROLL_OFFSET, joints=J(5, ax_x)),
        Body(f"{p}_link6", f"{p}_link5", last_roll, joints=J(6, ax_my),
             geoms=(_capsule_along(WRIST_OFFSET, name=f"{p}_link6"),)),
        Body(f"{p}_link7", f"{p}_link6", WHEEL_MOUNT, WRIST_OFFSET, joints=J(7, ax_x),
             geoms=(_capsule_along(WHEEL_OFFSET, radius=0.045, name=f"{p}_link7"),),
             sites=(Site(f"{p}_skate", WHEEL_OFFSET, wheel_site_quat),)),
        Body(f"{p}_wheel", f"{p}_link7", WHEEL, WHEEL_OFFSET, quat_from_rpy(-PI / 2, 0, 0),
             (Joint(f"{p}_wheel", "hinge", (0.0, 0.0, 1.0), None, WHEEL_DAMPING, 0.0),),
             geoms=(Geom("sphere", (WHEEL_RADIUS,), name=f"{p}_wheel", rgba=(0.1, 0.1, 0.1, 1)),)),
    ]


def nominal_qpos() -> dict[str, float]:
    """The nominal skating pose by joint name: limbs 1 and 3 as given, 2 and 4 mirrored."""
    q = {}
    for k, limb in enumerate(LIMB_NAMES):
        sign = 1.0 if k in (0, 2) else -1.0  # limb1 and limb3 as given, limb2/limb4 flipped
        for i, v in enumerate(NOMINAL_LIMB13, start=1):
            q[f"{limb}_j{i}"] = sign * v
    return q


def _orient_skate_sites(bodies: list[Body], q: dict[str, float]) -> list[Body]:
    """Give each skate site the frame (x rolling direction, y axle, z up) at the
    nominal pose, expressed in the wheel mount's frame."""
    proto = Robot("proto", tuple(bodies), (), (), ())
    fk = ForwardKinematics(proto)
    qv = np.array([q.get(n, 0.0) for n in proto.joint_names])
    poses = fk.bodies(qv)
    out = []
    for b in bodies:
        if b.sites and b.name.endswith("_link7"):
            R_mount, _ = poses[b.name]
            R_wheel, _ = poses[b.name.replace("_link7", "_wheel")]
            axle = R_wheel[:, 2] * np.sign(R_wheel[1, 2])  # axle pointing body +y
            up = np.array([0.0, 0.0, 1.0])
            y = axle - up * (axle @ up)
            y /= np.linalg.norm(y)
            x = np.cross(y, up)
            R_site_body = np.column_stack([x, y, up])
            R_local = R_mount.T @ R_site_body
            quat = quat_from_matrix(R_local)
            site = Site(b.sites[0].name, b.sites[0].pos, quat)
            b = Body(b.name, b.parent, b.inertial, b.pos, b.quat, b.joints, b.geoms, (site,), b.visuals)
        out.append(b)
    return out


def _ranged(bodies: list[Body], q: dict[str, float]) -> list[Body]:
    out = []
    for b in bodies:
        joints = tuple(
            Joint(j.name, j.kind, j.axis, (q[j.name] - PI / 2, q[j.name] + PI / 2), j.damping, j.armature)
            if j.name in q else j for j in b.joints)
        out.append(Body(b.name, b.parent, b.inertial, b.pos, b.quat, joints, b.geoms, b.sites, b.visuals))
    return out


def robosimian() -> Robot:
    """The full robot in its nominal skating pose (limb order fr, rr, rl, fl)."""
    bodies = [torso_body()]
    for limb, pos, rpy in LIMB_MOUNTS:
        bodies += _limb_bodies(limb, pos, rpy)
    q = nominal_qpos()
    bodies = _ranged(_orient_skate_sites(bodies, q), q)
    actuators = []
    for limb in LIMB_NAMES:
        for i in range(1, 8):
            actuators.append(Actuator(f"{limb}_j{i}", **(SERVO_WRIST if i == 7 else SERVO_PROXIMAL)))
    excludes = []
    names = [b.name for b in bodies]
    for limb in LIMB_NAMES:
        chain = ["torso"] + [n for n in names if n.startswith(limb + "_")]
        # a limb never collides with itself, and its first links sit inside the torso
        for i, a in enumerate(chain):
            for b in chain[i + 1:]:
                excludes.append((a, b))
    robot = Robot("robosimian", tuple(bodies), tuple(actuators),
                  tuple(f"{l}_skate" for l in LIMB_NAMES), tuple(f"{l}_wheel" for l in LIMB_NAMES),
                  q, 0.0, tuple(excludes))
    return _with_standing_height(robot)


def _with_standing_height(robot: Robot) -> Robot:
    skates = ForwardKinematics(robot).skate_states(robot.default_joint_vector())
    h = float(-skates[:, 2].mean() + WHEEL_RADIUS)
    return Robot(robot.name, robot.bodies, robot.actuators, robot.skate_sites, robot.skate_bodies,
                 robot.default_qpos, h, robot.collision_excludes)


def nominal_skate_states() -> np.ndarray:
    """(4, 4) skate (x, y, z, phi) in the body frame at the nominal pose."""
    r = robosimian()
    return ForwardKinematics(r).skate_states(r.default_joint_vector())
