"""How a PyBullet client holds a description: links from bodies and joint chains (with
armature as inertia), collision shapes, the excluded pairs, the terrain's height field.
The choices are explained in :mod:`skatesim.backends.pybullet_batch`'s module doc; this is
:class:`~skatesim.backends.pybullet_batch.PybulletBatch`'s building half (a mixin)."""
from __future__ import annotations

import numpy as np
import pybullet as pb

from skatesim.backends.base import SimulationError
from skatesim.description import Body
from skatesim.rotations import quat_from_matrix

# An upper bound: Bullet stops at its residual threshold first (10, 50 and 100
# give the same standing robot to 1e-9 m).
SOLVER_ITERATIONS = 100
JOINT_LINK_MASS = 1e-6  # mass and principal moments of the links between chained joints
# A contact point counts as touching when its signed distance is at most this,
# as MuJoCo's (margin 0); Bullet also keeps speculative points a little apart.
CONTACT_DISTANCE = 0.0
RAY_TOP = 50.0
RAY_BATCH = 8000
# Amplitude scales up to this are applied in place (see PybulletBatch._make_terrain).
AMPLITUDE_CAPACITY = 2.0

_SHAPES = {"box": pb.GEOM_BOX, "sphere": pb.GEOM_SPHERE, "capsule": pb.GEOM_CAPSULE,
           "cylinder": pb.GEOM_CYLINDER}


def xyzw(q):
    """(w, x, y, z) -> PyBullet's (x, y, z, w)."""
    return [q[1], q[2], q[3], q[0]]


def wxyz(q):
    """PyBullet's (x, y, z, w) -> (w, x, y, z)."""
    return np.array([q[3], q[0], q[1], q[2]])


def _flywheel(joint) -> np.ndarray:
    """The inertia ``a n n^T`` that stands in for a hinge's armature ``a``."""
    if joint is None or joint.kind != "hinge":
        return np.zeros((3, 3))
    n = np.asarray(joint.axis)
    return joint.armature * np.outer(n, n)


def armature_augmentation(body: Body) -> np.ndarray:
    """Inertia (3x3, body frame, about the COM) added to the link that carries
    ``body``: the armature of the body's last joint (earlier joints of a chain
    put theirs on their joint links). See the module doc."""
    return _flywheel(body.joints[-1] if body.joints else None)


def _principal(inertia: np.ndarray):
    """Principal moments and the (w, x, y, z) orientation of their frame."""
    if not np.any(inertia):
        return np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
    moments, V = np.linalg.eigh(inertia)
    if np.linalg.det(V) < 0:
        V[:, 2] = -V[:, 2]
    return moments, np.array(quat_from_matrix(V))


class _Link:
    """One PyBullet link: a description body, or a joint link inside a chain."""

    def __init__(self, body, parent, pos, quat, joint, mass, com, inertia, geoms):
        self.body, self.parent, self.joint = body, parent, joint
        self.pos, self.quat = list(pos), tuple(quat)
        self.mass, self.com = mass, list(com)
        self.moments, self.iquat = _principal(inertia)
        self.geoms = geoms


def _weld_filter(robot) -> set[frozenset]:
    """Body pairs MuJoCo never collides (same weld, or parent/child welds), plus
    the description's excludes."""
    by_name = {b.name: b for b in robot.bodies}
    weld = {}
    for b in robot.bodies:
        weld[b.name] = b.name if (b.parent is None or b.joints) else weld[b.parent]

    def weld_parent(name):
        p = by_name[weld[name]].parent
        return None if p is None else weld[p]

    names = [b.name for b in robot.bodies if b.geoms]
    out = {frozenset(p) for p in robot.collision_excludes}
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            wa, wb = weld[a], weld[b]
            if wa == wb or wa == weld_parent(b) or wb == weld_parent(a):
                out.add(frozenset((a, b)))
    return out


class PybulletBuild:
    """Building one client's bodies and terrain for :class:`PybulletBatch` (it provides
    ``scene``, ``num_envs``, ``clients`` and the terrain bookkeeping these methods fill)."""

    def _layout(self):
        robot = self.scene.robot
        links: list[_Link] = []
        body_link = {robot.bodies[0].name: -1}
        joint_link = {}
        for b in robot.bodies[1:]:
            parent = body_link[b.parent]
            chain = b.joints or (None,)
            for k, j in enumerate(chain):
                last = k == len(chain) - 1
                if j is not None and j.armature > 0 and j.kind == "slide":
                    raise SimulationError(f"joint '{j.name}': slide armature has no PyBullet realisation")
                aug = _flywheel(j)
                pos, quat = (b.pos, b.quat) if k == 0 else ((0, 0, 0), (1, 0, 0, 0))
                if last:
                    inert = b.inertial
                    mass = 0.0 if inert is None else inert.mass
                    com = (0, 0, 0) if inert is None else inert.com
                    I = (np.zeros((3, 3)) if inert is None else inert.matrix) + aug
                    links.append(_Link(b.name, parent, pos, quat, j, mass, com, I, b.geoms))
                else:
                    I = JOINT_LINK_MASS * np.eye(3) + aug
                    links.append(_Link(None, parent, pos, quat, j, JOINT_LINK_MASS, (0, 0, 0), I, ()))
                parent = len(links) - 1
                if j is not None:
                    joint_link[j.name] = parent
            body_link[b.name] = parent
        self._links = links
        self._body_link = body_link
        r = robot.bodies[0].inertial
        self._root_com = np.array(r.com)
        self._root_moments, self._root_iquat = _principal(r.matrix)
        self._root_iquat_conj = self._root_iquat * np.array([1.0, -1.0, -1.0, -1.0])
        self.joint_index = [joint_link[n] for n in self.joint_names]
        self._act_joints = [self.joint_index[i] for i in self.actuated_index]
        damp = np.array([j.damping for j in robot.joints])
        self._damped = np.flatnonzero(damp > 0)
        self._damping = damp[self._damped]
        # joints that get an explicit torque (servo or damping), and where each lands in it
        self._torque_joints = sorted(set(self._act_joints) | {self.joint_index[d] for d in self._damped})
        col = {j: n for n, j in enumerate(self._torque_joints)}
        self._act_col = [col[j] for j in self._act_joints]
        self._damp_col = [col[self.joint_index[d]] for d in self._damped]
        # PyBullet link index + 1 -> description body index (-1: joint link)
        names = [b.name for b in robot.bodies]
        self._link_body = np.array([0] + [names.index(l.body) if l.body else -1 for l in links])
        skate = {names.index(n) for n in robot.skate_bodies}
        self._link_nonskate = np.array([i >= 0 and i not in skate for i in self._link_body])
        self._excluded = [(body_link[a], body_link[b]) for a, b in map(tuple, _weld_filter(robot))]

    def _shape(self, cid, geoms) -> int:
        if not geoms:
            return -1
        kw = dict(shapeTypes=[], radii=[], halfExtents=[], lengths=[],
                  collisionFramePositions=[], collisionFrameOrientations=[])
        for g in geoms:
            kw["shapeTypes"].append(_SHAPES[g.kind])
            kw["radii"].append(g.size[0] if g.kind != "box" else 0.0)
            kw["halfExtents"].append(list(g.size) if g.kind == "box" else [0.0, 0.0, 0.0])
            kw["lengths"].append(2 * g.size[1] if g.kind in ("capsule", "cylinder") else 0.0)
            kw["collisionFramePositions"].append(list(g.pos))
            kw["collisionFrameOrientations"].append(xyzw(g.quat))
        return pb.createCollisionShapeArray(physicsClientId=cid, **kw)

    def _build_env(self):
        cid = pb.connect(pb.DIRECT)
        if cid < 0:
            raise SimulationError("could not open a PyBullet DIRECT client")
        self.clients.append(cid)
        sc = self.scene
        pb.setGravity(*sc.gravity, physicsClientId=cid)
        pb.setPhysicsEngineParameter(fixedTimeStep=sc.dt, numSubSteps=0,
                                     numSolverIterations=self.solver_iterations,
                                     enableConeFriction=1, deterministicOverlappingPairs=1,
                                     physicsClientId=cid)
        root = sc.robot.bodies[0]
        L = self._links
        rid = pb.createMultiBody(
            baseMass=root.inertial.mass, baseCollisionShapeIndex=self._shape(cid, root.geoms),
            baseVisualShapeIndex=-1, basePosition=[0, 0, 0], baseOrientation=[0, 0, 0, 1],
            baseInertialFramePosition=list(self._root_com),
            baseInertialFrameOrientation=xyzw(self._root_iquat),
            linkMasses=[l.mass for l in L],
            linkCollisionShapeIndices=[self._shape(cid, l.geoms) for l in L],
            linkVisualShapeIndices=[-1] * len(L),
            linkPositions=[l.pos for l in L], linkOrientations=[xyzw(l.quat) for l in L],
            linkInertialFramePositions=[l.com for l in L],
            linkInertialFrameOrientations=[xyzw(l.iquat) for l in L],
            linkParentIndices=[l.parent + 1 for l in L],
            linkJointTypes=[pb.JOINT_FIXED if l.joint is None else
                            pb.JOINT_REVOLUTE if l.joint.kind == "hinge" else pb.JOINT_PRISMATIC for l in L],
            linkJointAxis=[[0, 0, 1] if l.joint is None else list(l.joint.axis) for l in L],
            flags=pb.URDF_USE_SELF_COLLISION, physicsClientId=cid)
        if rid < 0:
            raise SimulationError(f"PyBullet refused robot '{sc.robot.name}'")
        self.robots.append(rid)
        # PyBullet silently drops localInertiaDiagonal when it shares a call
        # with linearDamping, angularDamping or maxJointVelocity: keep them apart.
        surface = dict(lateralFriction=1.0, rollingFriction=0.0, spinningFriction=0.0, restitution=0.0)
        pb.changeDynamics(rid, -1, localInertiaDiagonal=list(self._root_moments), physicsClientId=cid, **surface)
        pb.changeDynamics(rid, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
        pb.changeDynamics(rid, -1, activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING, physicsClientId=cid)
        for i, l in enumerate(L):
            kw = dict(surface, localInertiaDiagonal=list(l.moments))
            if l.joint is not None:
                kw["jointDamping"] = 0.0  # damping is applied as an explicit torque
                if l.joint.range is not None:
                    kw["jointLowerLimit"], kw["jointUpperLimit"] = l.joint.range
            pb.changeDynamics(rid, i, physicsClientId=cid, **kw)
            pb.changeDynamics(rid, i, maxJointVelocity=1e4, physicsClientId=cid)
        for a, b in self._excluded:
            pb.setCollisionFilterPair(rid, rid, a, b, 0, physicsClientId=cid)
        if self.joint_index:
            pb.setJointMotorControlArray(rid, self.joint_index, pb.VELOCITY_CONTROL,
                                         forces=[0.0] * len(self.joint_index), physicsClientId=cid)
        self.terrains.append(-1)
        self._terrain_shapes.append(-1)

    # -- terrain -----------------------------------------------------------
    def _heightfield(self, cid, scale, replace=-1) -> int:
        """The grid's heights about their mid-range, times ``scale``."""
        t = self.scene.terrain
        nrow, ncol = t.heights.shape
        dx, dy = t.spacing
        data = (scale * self._centred_heights).ravel().tolist()
        kw = {} if replace < 0 else dict(replaceHeightfieldIndex=replace)
        return pb.createCollisionShape(
            pb.GEOM_HEIGHTFIELD, meshScale=[dx, dy, 1.0], heightfieldData=data,
            numHeightfieldRows=ncol, numHeightfieldColumns=nrow,  # PyBullet's "rows" run along x
            flags=pb.GEOM_CONCAVE_INTERNAL_EDGE, physicsClientId=cid, **kw)

    def _make_terrain(self, i: int, capacity: float):
        """(Re)create env i's ground. A height field is built at ``capacity``
        times the centred heights, which fixes Bullet's bounding box (and its
        internal-edge table) for every amplitude scale up to ``capacity``;
        smaller scales then rewrite the samples in place. Growing the capacity
        leaves the old shape behind (PyBullet keeps a removed body's shape in
        use), so it doubles each time."""
        cid, t = self.clients[i], self.scene.terrain
        if self.terrains[i] >= 0:
            pb.removeBody(self.terrains[i], physicsClientId=cid)
        shape = (pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=cid) if t.is_flat
                 else self._heightfield(cid, capacity))
        body = pb.createMultiBody(0, shape, -1, [0, 0, 0], [0, 0, 0, 1], physicsClientId=cid)
        pb.changeDynamics(body, -1, rollingFriction=0.0, spinningFriction=0.0, restitution=0.0,
                          physicsClientId=cid)
        self.terrains[i], self._terrain_shapes[i] = body, shape
        self._terrain_capacity[i] = capacity
        self._terrain_scale[i] = capacity
