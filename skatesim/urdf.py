"""The robot description as URDF, for tools that read URDF (PyBullet's loadURDF,
ROS, visualisers). Built from the description alone.

A body with several joints (the simple system's skate base: slides x, y, z and
a yaw hinge, chained at one frame) becomes a chain of massless links
``<body>__<joint>``, one URDF joint each, the last carrying the body's inertia
and shapes. Unlimited hinges are ``continuous``; unlimited slides get
``UNLIMITED_SLIDE`` m (URDF needs limits on a prismatic joint). Inertia is the
description's (PyBullet's backend adds the armature itself; URDF has none).
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from skatesim.atomic import write_all
from skatesim.description import Body, Geom, Robot
from skatesim.rotations import quat_to_matrix

UNLIMITED_SLIDE = 100.0  # m


def _f(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def _rpy(quat) -> tuple[float, float, float]:
    """URDF's fixed-axis roll, pitch, yaw (R = Rz Ry Rx) of a (w, x, y, z) quaternion."""
    R = quat_to_matrix(np.asarray(quat, dtype=float))
    cos_pitch = math.hypot(R[2, 1], R[2, 2])
    pitch = math.atan2(-R[2, 0], cos_pitch)
    if cos_pitch < 1e-9:  # pitch +-90 deg (RoboSimian's limb mounts): roll and yaw share one axis
        return math.atan2(-R[1, 2], R[1, 1]), pitch, 0.0
    return math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])


def _origin(parent: ET.Element, pos, quat) -> None:
    ET.SubElement(parent, "origin", xyz=_f(pos), rpy=_f(_rpy(quat)))


def _shape(parent: ET.Element, tag: str, g: Geom) -> None:
    el = ET.SubElement(parent, tag, name=g.name or tag)
    _origin(el, g.pos, g.quat)
    geo = ET.SubElement(el, "geometry")
    if g.kind == "box":
        ET.SubElement(geo, "box", size=_f(2 * np.asarray(g.size)))
    elif g.kind == "sphere":
        ET.SubElement(geo, "sphere", radius=repr(float(g.size[0])))
    else:  # capsule, cylinder: (radius, half length) along z
        ET.SubElement(geo, g.kind, radius=repr(float(g.size[0])), length=repr(2 * float(g.size[1])))
    if tag == "visual":
        mat = ET.SubElement(el, "material", name=f"{g.name or 'm'}_rgba")
        ET.SubElement(mat, "color", rgba=_f(g.rgba))


def _link(root: ET.Element, name: str, body: Body | None) -> None:
    link = ET.SubElement(root, "link", name=name)
    # massless frames say so: a reader's default (PyBullet: 1 kg) would add mass
    inertial = body.inertial if body is not None else None
    el = ET.SubElement(link, "inertial")
    ET.SubElement(el, "origin", xyz=_f(inertial.com if inertial else (0, 0, 0)), rpy="0 0 0")
    ET.SubElement(el, "mass", value=repr(float(inertial.mass) if inertial else 0.0))
    ixx, iyy, izz, ixy, ixz, iyz = inertial.inertia if inertial else (0.0,) * 6
    ET.SubElement(el, "inertia", ixx=repr(ixx), iyy=repr(iyy), izz=repr(izz), ixy=repr(ixy), ixz=repr(ixz),
                  iyz=repr(iyz))
    if body is None:  # an intermediate frame of a multi-joint body
        return
    for g in body.geoms:
        _shape(link, "collision", g)
    for g in body.visuals or body.geoms:
        _shape(link, "visual", g)


def robot_urdf(robot: Robot) -> str:
    """URDF text of ``robot`` (the root body is the floating base link)."""
    root = ET.Element("robot", name=robot.name)
    limits = {a.joint: a for a in robot.actuators}
    for b in robot.bodies:
        joints = list(b.joints) if b.parent is not None else []
        parent = b.parent
        if b.parent is not None and not joints:
            joints = [None]  # welded: one fixed joint
        for k, j in enumerate(joints):
            last = k == len(joints) - 1
            child = b.name if last else f"{b.name}__{j.name}"
            _link(root, child, b if last else None)
            kind = "fixed" if j is None else ("prismatic" if j.kind == "slide" else
                                              "revolute" if j.range is not None else "continuous")
            el = ET.SubElement(root, "joint", name=j.name if j else f"{b.name}__fixed", type=kind)
            if k == 0:
                _origin(el, b.pos, b.quat)
            ET.SubElement(el, "parent", link=parent)
            ET.SubElement(el, "child", link=child)
            if j is not None:
                ET.SubElement(el, "axis", xyz=_f(j.axis))
                act = limits.get(j.name)
                lo, hi = j.range if j.range is not None else (-UNLIMITED_SLIDE, UNLIMITED_SLIDE)
                if kind != "continuous":
                    ET.SubElement(el, "limit", lower=repr(float(lo)), upper=repr(float(hi)),
                                  effort=repr(float(act.torque_limit) if act else 0.0),
                                  velocity=repr(float(act.velocity_limit) if act else 0.0))
                ET.SubElement(el, "dynamics", damping=repr(float(j.damping)), friction="0")
            parent = child
        if b.parent is None:
            _link(root, b.name, b)
    ET.indent(root)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def write_urdf(robot: Robot, path) -> Path:
    """Write ``robot`` as URDF to ``path``, whole or not at all (a failure names the path)."""
    path = Path(path)
    write_all({path: robot_urdf(robot).encode()})
    return path
