"""The robot description: bodies, inertials, joints, actuators, collision geoms and
sites, as typed dataclasses validated at construction.

Conventions (fixed here, not by an engine):
- SI units; z up; quaternions (w, x, y, z).
- A body's ``pos``/``quat`` is its frame relative to its parent's frame.
- Inertia is given about the centre of mass, in the body frame, as
  (ixx, iyy, izz, ixy, ixz, iyz).
- Joint order is the order of joints met walking ``bodies`` in list order
  (bodies must be listed parent before child); this order is the state layout.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from skatesim import validation as v

class DescriptionError(ValueError):
    """A malformed robot, terrain or scene description."""


# the project's checks (skatesim.validation), raising DescriptionError
_fail = functools.partial(v.fail, error=DescriptionError)
_vec = functools.partial(v.vector, error=DescriptionError)


def _unit_quat(where, name, q):
    q = _vec(where, name, q, 4)
    if abs(math.sqrt(sum(c * c for c in q)) - 1.0) > 1e-6:
        _fail(where, name, q, "must be a unit quaternion (w, x, y, z)")
    return q


@dataclass(frozen=True)
class Inertial:
    """A body's mass (kg), centre of mass (m, body frame) and inertia about it (kg m^2)."""
    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # (ixx, iyy, izz, ixy, ixz, iyz) about the COM in the body frame.
    inertia: tuple[float, float, float, float, float, float] = (0.0,) * 6

    def __post_init__(self):
        where = "Inertial"
        if not (math.isfinite(self.mass) and self.mass > 0):
            _fail(where, "mass", self.mass, "must be a positive finite number (kg)")
        object.__setattr__(self, "com", _vec(where, "com", self.com, 3))
        inertia = _vec(where, "inertia", self.inertia, 6)
        m = self.matrix_of(inertia)
        eig = np.linalg.eigvalsh(m)
        if eig.min() <= 0:
            _fail(where, "inertia", inertia, "must be positive definite")
        # triangle inequality on principal moments (physical realisability)
        a, b, c = sorted(eig)
        if a + b < c * (1 - 1e-9):
            _fail(where, "inertia", inertia, "violates the triangle inequality of principal moments")
        object.__setattr__(self, "inertia", inertia)

    @staticmethod
    def matrix_of(inertia) -> np.ndarray:
        """The symmetric 3x3 inertia matrix of an (ixx, iyy, izz, ixy, ixz, iyz) tuple."""
        ixx, iyy, izz, ixy, ixz, iyz = inertia
        return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])

    @property
    def matrix(self) -> np.ndarray:
        """This inertia as a 3x3 matrix (kg m^2, about the COM, body frame)."""
        return self.matrix_of(self.inertia)


GEOM_KINDS = ("box", "sphere", "capsule", "cylinder")


@dataclass(frozen=True)
class Geom:
    """A collision shape. ``size``: box half-extents (3); sphere (r,);
    capsule and cylinder (r, half_length) along the geom's local z."""

    kind: str
    size: tuple[float, ...]
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    name: str = ""
    # Sliding friction coefficient. The terrain's friction is the one in force
    # at the ground (both backends make the terrain's value win, see backends).
    friction: float = 1.0
    rgba: tuple[float, float, float, float] = (0.6, 0.6, 0.65, 1.0)

    def __post_init__(self):
        where = f"Geom '{self.name}'"
        if self.kind not in GEOM_KINDS:
            _fail(where, "kind", self.kind, f"must be one of {GEOM_KINDS}")
        n = {"box": 3, "sphere": 1, "capsule": 2, "cylinder": 2}[self.kind]
        size = _vec(where, "size", self.size, n)
        if min(size) <= 0:
            _fail(where, "size", size, "must be positive")
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "pos", _vec(where, "pos", self.pos, 3))
        object.__setattr__(self, "quat", _unit_quat(where, "quat", self.quat))
        if not (math.isfinite(self.friction) and self.friction >= 0):
            _fail(where, "friction", self.friction, "must be >= 0")


JOINT_KINDS = ("hinge", "slide")


@dataclass(frozen=True)
class Joint:
    """A hinge or slide joint at its body's frame origin, with limits and passive dynamics."""
    name: str
    kind: str
    axis: tuple[float, float, float]
    range: tuple[float, float] | None = None  # rad or m; None: unlimited
    damping: float = 0.0  # passive viscous damping (N m s/rad or N s/m)
    armature: float = 0.0  # reflected rotor inertia (kg m^2 or kg)

    def __post_init__(self):
        where = f"Joint '{self.name}'"
        if not self.name:
            _fail(where, "name", self.name, "must not be empty")
        if self.kind not in JOINT_KINDS:
            _fail(where, "kind", self.kind, f"must be one of {JOINT_KINDS}")
        axis = _vec(where, "axis", self.axis, 3)
        if abs(math.sqrt(sum(a * a for a in axis)) - 1.0) > 1e-9:
            _fail(where, "axis", axis, "must be a unit vector")
        object.__setattr__(self, "axis", axis)
        if self.range is not None:
            lo, hi = _vec(where, "range", self.range, 2)
            if not lo < hi:
                _fail(where, "range", self.range, "must be (low, high) with low < high")
            object.__setattr__(self, "range", (lo, hi))
        for f in ("damping", "armature"):
            val = getattr(self, f)
            if not (math.isfinite(val) and val >= 0):
                _fail(where, f, val, "must be >= 0")


@dataclass(frozen=True)
class Site:
    """A named frame on a body (pose relative to the body), e.g. a skate's wheel centre."""
    name: str
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    def __post_init__(self):
        where = f"Site '{self.name}'"
        object.__setattr__(self, "pos", _vec(where, "pos", self.pos, 3))
        object.__setattr__(self, "quat", _unit_quat(where, "quat", self.quat))


@dataclass(frozen=True)
class Body:
    """A rigid link: its frame relative to the parent, inertia, joints, collision shapes and sites."""
    name: str
    parent: str | None  # None only for the root body (which floats freely)
    inertial: Inertial | None
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    joints: tuple[Joint, ...] = ()  # chained in order, all at the body frame origin
    geoms: tuple[Geom, ...] = ()
    sites: tuple[Site, ...] = ()
    # Visual-only boxes (half extents, pos) for rendering; never collide.
    visuals: tuple[Geom, ...] = ()

    def __post_init__(self):
        where = f"Body '{self.name}'"
        if not self.name:
            _fail(where, "name", self.name, "must not be empty")
        object.__setattr__(self, "pos", _vec(where, "pos", self.pos, 3))
        object.__setattr__(self, "quat", _unit_quat(where, "quat", self.quat))
        for f in ("joints", "geoms", "sites", "visuals"):
            object.__setattr__(self, f, tuple(getattr(self, f)))


@dataclass(frozen=True)
class Actuator:
    """A joint-space PD servo. The one control law, realised identically by
    every backend as a joint torque computed at every physics step:

        ref  <- ref + clip(target - ref, -v_max dt, +v_max dt)   (reference slew)
        tau   = clip(kp (ref - q) - kd qdot, -tau_max, tau_max)

    ``velocity_limit`` bounds how fast the servo reference moves (the joint's
    speed rating); ``torque_limit`` saturates the torque.
    """

    joint: str
    kp: float
    kd: float
    torque_limit: float
    velocity_limit: float

    def __post_init__(self):
        where = f"Actuator '{self.joint}'"
        for f in ("kp", "kd", "torque_limit", "velocity_limit"):
            val = getattr(self, f)
            if not (math.isfinite(val) and val > 0) and not (f == "kd" and val == 0):
                _fail(where, f, val, "must be a positive finite number")


@dataclass(frozen=True)
class Robot:
    """A whole robot: bodies parent before child, servos, skates and the nominal pose."""
    name: str
    bodies: tuple[Body, ...]
    actuators: tuple[Actuator, ...]
    # One site per skate, in the paper's order (1 front-right, 2 rear-right,
    # 3 rear-left, 4 front-left). Skate states are these sites' poses.
    skate_sites: tuple[str, ...]
    # Bodies whose ground contact counts as skating (the wheels).
    skate_bodies: tuple[str, ...]
    # Default joint positions (the nominal skating pose), by joint name.
    default_qpos: dict[str, float] = field(default_factory=dict)
    # Height of the root body origin above flat ground when standing in the
    # default pose (wheels just touching).
    standing_height: float = 0.0
    # Body pairs that never collide with each other (in both engines).
    collision_excludes: tuple[tuple[str, str], ...] = ()

    def __post_init__(self):
        where = f"Robot '{self.name}'"
        object.__setattr__(self, "bodies", tuple(self.bodies))
        object.__setattr__(self, "actuators", tuple(self.actuators))
        if not self.bodies:
            _fail(where, "bodies", self.bodies, "must not be empty")
        seen: set[str] = set()
        roots = 0
        for b in self.bodies:
            if b.name in seen:
                _fail(where, "bodies", b.name, "is a duplicate body name")
            if b.parent is None:
                roots += 1
            elif b.parent not in seen:
                _fail(f"Body '{b.name}'", "parent", b.parent,
                      "names no body listed before it (unknown parent body)")
            seen.add(b.name)
        if roots != 1 or self.bodies[0].parent is not None:
            _fail(where, "bodies", [b.name for b in self.bodies if b.parent is None],
                  "must start with exactly one root body (parent None)")
        root = self.bodies[0]
        if root.pos != (0.0, 0.0, 0.0) or root.quat != (1.0, 0.0, 0.0, 0.0):
            _fail(f"Body '{root.name}'", "pos/quat", (root.pos, root.quat),
                  "must be identity for the root body: its pose is the free-floating state")
        jnames = self.joint_names
        if len(set(jnames)) != len(jnames):
            _fail(where, "joints", jnames, "contains duplicate joint names")
        driven: set[str] = set()
        for a in self.actuators:
            if a.joint not in jnames:
                _fail(f"Actuator '{a.joint}'", "joint", a.joint, "names no joint of the robot")
            if a.joint in driven:
                _fail(where, "actuators", a.joint, "drives a joint that another actuator drives already")
            driven.add(a.joint)
        object.__setattr__(self, "standing_height",
                           v.number(where, "standing_height", self.standing_height, error=DescriptionError))
        sites = {s.name for b in self.bodies for s in b.sites}
        for s in self.skate_sites:
            if s not in sites:
                _fail(where, "skate_sites", s, "names no site of the robot")
        for s in self.skate_bodies:
            if s not in seen:
                _fail(where, "skate_bodies", s, "names no body of the robot")
        for k, q in self.default_qpos.items():
            if k not in jnames:
                _fail(where, "default_qpos", k, "names no joint of the robot")
            if not math.isfinite(q):
                _fail(where, f"default_qpos[{k}]", q, "must be finite")
        for pair in self.collision_excludes:
            for n in pair:
                if n not in seen:
                    _fail(where, "collision_excludes", pair, "names an unknown body")

    @property
    def joints(self) -> list[Joint]:
        """All joints in state order (bodies in list order)."""
        return [j for b in self.bodies for j in b.joints]

    @property
    def joint_names(self) -> list[str]:
        """Joint names in state order."""
        return [j.name for j in self.joints]

    @property
    def actuated_joint_names(self) -> list[str]:
        """Names of the servo-driven joints, in actuator order."""
        return [a.joint for a in self.actuators]

    def body(self, name: str) -> Body:
        """The body called ``name`` (KeyError if there is none)."""
        for b in self.bodies:
            if b.name == name:
                return b
        raise KeyError(f"robot '{self.name}' has no body '{name}'")

    @property
    def total_mass(self) -> float:
        """Sum of the body masses (kg)."""
        return sum(b.inertial.mass for b in self.bodies if b.inertial is not None)

    def default_joint_vector(self) -> np.ndarray:
        """The nominal pose as a joint vector in state order (0 for joints it leaves out)."""
        return np.array([self.default_qpos.get(n, 0.0) for n in self.joint_names])
