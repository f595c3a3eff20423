"""The paper's simple "representative" system (SS).

The RoboSimian torso, and at each of the four skate positions a floating base:
an upper link moved by slide joints along the body's x, y and z, a lower link
turned by a yaw hinge (the skate's phi), and a passive wheel. As the paper
says, each limb's mass without its wheel (18.65 - 1.4993 kg) is split evenly
between the two links, so the total mass equals the full robot's.

The skate sites sit at the wheel centres, at exactly the full robot's nominal
skate positions, so the two systems' skate states are directly comparable
(the joint values of the slides are offsets from that nominal position).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skatesim.description import Actuator, Body, Geom, Inertial, Joint, Robot, Site
from skatesim.rotations import quat_from_rpy
from skatesim.robots import robosimian as rs

LIMB_MASS_NO_WHEEL = (
    3 * rs.PITCH_LINK.mass + 3 * rs.ROLL_LINK.mass + sum(rs.FT_MASSES) + rs.WHEEL_MOUNT.mass)
LINK_MASS = LIMB_MASS_NO_WHEEL / 2
LINK_HALF = (0.05, 0.05, 0.075)  # box links 0.10 x 0.10 x 0.15 m
UPPER_HEIGHT = 0.30  # upper link centre above the wheel centre
LOWER_HEIGHT = 0.15  # lower link (yaw hinge) centre above the wheel centre
SLIDE_RANGE = 0.25

# kd = 1000 diverges at the 2 ms step (measured); 400 keeps a 2.5x margin.
SERVO_SLIDE = dict(kp=20000.0, kd=400.0, torque_limit=3000.0, velocity_limit=1.0)
SERVO_YAW = dict(kp=300.0, kd=6.0, torque_limit=100.0, velocity_limit=1.0)


def _box_inertial(m, half):
    a, b, c = (2 * h for h in half)
    return Inertial(m, (0, 0, 0), (m * (b * b + c * c) / 12, m * (a * a + c * c) / 12,
                                   m * (a * a + b * b) / 12, 0, 0, 0))


@dataclass(frozen=True)
class SimpleParams:
    """What sets the simple system apart from a kinematic stand-in: the slide servos per
    axis (x, y, z), the yaw servo, the two base links' masses, the yaw link's inertia about
    its hinge, and point masses added to the torso (kg, body-frame position) so the total
    stays the full robot's. The defaults are today's model ("simple", also "simple-stiff")."""
    slides: tuple[dict, dict, dict] = (SERVO_SLIDE, SERVO_SLIDE, SERVO_SLIDE)
    yaw: dict = field(default_factory=lambda: dict(SERVO_YAW))
    upper_mass: float = LINK_MASS
    lower_mass: float = LINK_MASS
    lower_izz: float | None = None  # None: the box's own
    torso_masses: tuple[tuple[float, tuple[float, float, float]], ...] = ()


def simple(name: str = "simple", params: SimpleParams | None = None) -> Robot:
    """The simple system: RoboSimian's torso with an x/y/z slide, yaw hinge and wheel per
    skate; ``params`` (default: today's stiff model) sets its servos and masses."""
    p = params or SimpleParams()
    nominal = rs.nominal_skate_states()
    torso = rs.torso_body()
    if p.torso_masses:
        torso = Body(torso.name, None, rs._combine(torso.inertial, list(p.torso_masses)), geoms=torso.geoms)
    bodies = [torso]
    actuators = []
    upper = _box_inertial(p.upper_mass, LINK_HALF)
    lower = _box_inertial(p.lower_mass, LINK_HALF)
    if p.lower_izz is not None:
        # a large yaw inertia on a small link: its other moments at least half of it (a disc)
        ixx = max(lower.inertia[0], p.lower_izz / 2)
        lower = Inertial(lower.mass, lower.com, (ixx, ixx, p.lower_izz, 0, 0, 0))
    for limb, (x, y, z, _) in zip(rs.LIMB_NAMES, nominal):
        slides = tuple(Joint(f"{limb}_{ax}", "slide", axis, (-SLIDE_RANGE, SLIDE_RANGE))
                       for ax, axis in (("x", (1, 0, 0)), ("y", (0, 1, 0)), ("z", (0, 0, 1))))
        yaw = Joint(f"{limb}_phi", "hinge", (0, 0, 1), (-np.pi / 2, np.pi / 2))
        bodies += [
            Body(f"{limb}_base", "torso", upper, (x, y, z + UPPER_HEIGHT), joints=slides,
                 visuals=(Geom("box", LINK_HALF, name=f"{limb}_base_vis"),)),
            Body(f"{limb}_yaw", f"{limb}_base", lower, (0, 0, LOWER_HEIGHT - UPPER_HEIGHT), joints=(yaw,),
                 sites=(Site(f"{limb}_skate", (0, 0, -LOWER_HEIGHT)),),
                 visuals=(Geom("box", LINK_HALF, name=f"{limb}_yaw_vis"),)),
            Body(f"{limb}_wheel", f"{limb}_yaw", rs.WHEEL, (0, 0, -LOWER_HEIGHT), quat_from_rpy(-np.pi / 2, 0, 0),
                 (Joint(f"{limb}_wheel", "hinge", (0, 0, 1), None, rs.WHEEL_DAMPING),),
                 geoms=(Geom("sphere", (rs.WHEEL_RADIUS,), name=f"{limb}_wheel", rgba=(0.1, 0.1, 0.1, 1)),)),
        ]
        actuators += [Actuator(j.name, **servo) for j, servo in zip(slides, p.slides)]
        actuators.append(Actuator(yaw.name, **p.yaw))
    standing = float(-nominal[:, 2].mean() + rs.WHEEL_RADIUS)
    excludes = tuple((a.name, b.name) for i, a in enumerate(bodies) for b in bodies[i + 1:])
    return Robot(name, tuple(bodies), tuple(actuators),
                 tuple(f"{l}_skate" for l in rs.LIMB_NAMES), tuple(f"{l}_wheel" for l in rs.LIMB_NAMES),
                 {}, standing, excludes)
