"""PyBullet batch: one DIRECT client per environment, built from the description.

Nothing is loaded from files: every robot is a ``createMultiBody`` with one
collision shape array per link, made at run time from the same
:class:`~skatesim.description.Scene` the MuJoCo backend compiles. The choices
that make the two engines comparable, and the places where PyBullet cannot say
what MuJoCo says:

Bodies and joints
    A description body with one joint is one PyBullet link; a body with no
    joint is a fixed link (so contacts still tell which body touched). A body
    with several joints (the simple robot's slide x, y, z) becomes a chain of
    links: every joint but the last moves a near-massless *joint link* (mass
    and principal moments 1e-6, no geometry, at the body origin) and the last
    moves the link that carries the body's inertial, geoms and sites. The
    chain composes exactly like MuJoCo's joints at one body origin.

Inertials
    PyBullet wants principal moments plus an inertial frame orientation, so
    the description's inertia matrix is diagonalised (``numpy.linalg.eigh``)
    and the moments set with ``changeDynamics(localInertiaDiagonal=...)``.
    PyBullet reports a link's (and the base's) pose at its inertial frame;
    everything here converts to the description's body frame (the joint frame,
    ``worldLinkFrame*`` of ``getLinkState``), so the base pose is the root
    body frame origin, as in MuJoCo.

Armature
    PyBullet has no armature. A hinge's armature ``a`` is added to the inertia
    of the link that hinge moves, as ``a n n^T`` about its COM (``n`` the
    axis): a flywheel fixed to the link. This is exact for the joint's own
    diagonal entry of the mass matrix, but unlike MuJoCo's (diagonal-only)
    armature it also couples into every upstream joint and the floating base
    whose motion turns that link about ``n``: on RoboSimian the 28 flywheels
    add 5.4 / 5.6 / 6.0 % to the whole-body rotational inertia about x / y / z
    at the nominal pose. (A geared rotor link with a gear constraint would be
    closer, but leaves a stiff 1:160 constraint to Bullet's iterative solver;
    an explicit -a qddot torque is unstable for a much larger than the link
    inertia, as here.) :func:`armature_augmentation`
    returns the added matrix; ``mass_properties`` reads back what the engine
    holds, augmentation included. Slide armature (added mass) cannot be
    realised without adding weight, so it is refused.

Servo and damping
    The default velocity motors are switched off (VELOCITY_CONTROL, force 0).
    At every physics step the shared law :func:`~skatesim.backends.base.pd_torque`
    is evaluated on the joint state at the start of the step and applied with
    TORQUE_CONTROL, plus passive damping as an explicit torque ``-d qdot``
    (MuJoCo's Euler integrator treats joint damping implicitly; the two agree
    while ``d dt / I`` is small, and every damping in the robots is 0 today).

Contact
    Friction combines by product in Bullet, so robot links get
    lateralFriction 1 and the terrain the environment's mu: the product is mu,
    as MuJoCo's terrain priority makes it. Rolling and spinning friction,
    restitution and PyBullet's default linear/angular drag (0.04) are 0.
    Self collision is on (``URDF_USE_SELF_COLLISION``) with MuJoCo's filter:
    bodies welded together or in parent/child weld groups never collide, nor
    do the description's ``collision_excludes``. The solver is Bullet's
    sequential impulse with ``SOLVER_ITERATIONS`` iterations, cone friction
    (MuJoCo's is elliptic), deterministic pair order, dt from the scene and no
    substeps. Contact and joint limits are rigid (Bullet's ERP) where MuJoCo's
    are soft (a saturated servo pushes a MuJoCo limit about 1.5 cm past it):
    that, and the armature above, are the inherent differences.
    ``getLinkState`` reports link frames in single precision (about 1e-7).

Terrain
    Flat ground is a GEOM_PLANE. A grid is a GEOM_HEIGHTFIELD with
    meshScale (dx, dy, 1), samples along x as PyBullet's "rows", flags
    GEOM_CONCAVE_INTERNAL_EDGE. Bullet centres the field on its bounding box,
    so the samples are stored about the grid's mid-range (min + max) / 2 and
    the body sits at the grid's (x, y) centre plus the environment's shift,
    at z = scale * mid-range. An amplitude scale rewrites the samples in place
    (``replaceHeightfieldIndex``): Bullet keeps the bounding box the field was
    created with, so it is created for scales up to ``AMPLITUDE_CAPACITY``.
    Re-creating fields per change is not an option: PyBullet never frees a
    height field once a body used it (about 17 MB each for a 141 x 121 grid).
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pybullet as pb

from skatesim.backends.base import Backend, SimulationError
from skatesim.backends.servo import BatchState, ServoPlan, pd_torque
from skatesim.backends.pybullet_build import (AMPLITUDE_CAPACITY, CONTACT_DISTANCE, RAY_BATCH, RAY_TOP,
                                              SOLVER_ITERATIONS, PybulletBuild, armature_augmentation, wxyz,
                                              xyzw)
from skatesim.description import Scene
from skatesim.rotations import quat_mul, quat_to_matrix

__all__ = ["AMPLITUDE_CAPACITY", "PybulletBatch", "armature_augmentation"]


class PybulletBatch(PybulletBuild, Backend):
    """N PyBullet DIRECT clients, stepped one after another in the calling thread."""

    name = "pybullet"
    inertia_stand_in = staticmethod(armature_augmentation)  # PyBullet has no armature (module doc)

    def __init__(self, scene: Scene, num_envs: int, solver_iterations: int = SOLVER_ITERATIONS):
        super().__init__(scene, num_envs)
        self.solver_iterations = int(solver_iterations)
        robot = scene.robot
        root = robot.bodies[0]
        if root.joints:
            raise SimulationError(f"root body '{root.name}' carries joints; the PyBullet backend "
                                  "realises the root as a free base only")
        if root.inertial is None:
            raise SimulationError(f"root body '{root.name}' needs an inertial (a massless base is fixed in PyBullet)")
        self._layout()
        self.clients: list[int] = []
        self.robots: list[int] = []
        self.terrains: list[int] = []
        self._terrain_shapes: list[int] = []
        self._terrain_scale = np.full(self.num_envs, np.nan)  # amplitude scale the field holds
        self._terrain_capacity = np.zeros(self.num_envs)  # largest scale it can hold in place
        if not scene.terrain.is_flat:
            h = scene.terrain.heights
            self._height_mid = (h.min() + h.max()) / 2
            self._centred_heights = h - self._height_mid
        self._flags = np.zeros((self.num_envs, 3), dtype=bool)  # torso, nonskate, self
        try:
            for _ in range(self.num_envs):
                self._build_env()
            self._apply_terrain_params(np.arange(self.num_envs))
            self.reset()
        except Exception:
            self.close()
            raise

    # -- the description, flattened into PyBullet links --------------------
    def _apply_terrain_params(self, ids):
        t = self.scene.terrain
        for i in ids:
            cid = self.clients[i]
            if t.is_flat:
                if self.terrains[i] < 0:
                    self._make_terrain(i, 1.0)
                pos = [0.0, 0.0, 0.0]
            else:
                scale = float(self.amplitude_scale[i])
                if self.terrains[i] < 0 or scale > self._terrain_capacity[i]:
                    grown = 2 * self._terrain_capacity[i] if self.terrains[i] >= 0 else AMPLITUDE_CAPACITY
                    self._make_terrain(i, max(grown, scale))
                if scale != self._terrain_scale[i]:
                    self._heightfield(cid, scale, replace=self._terrain_shapes[i])
                    self._terrain_scale[i] = scale
                pos = [sum(t.x_range) / 2 + self.shift[i, 0], sum(t.y_range) / 2 + self.shift[i, 1],
                       scale * self._height_mid]
            pb.resetBasePositionAndOrientation(self.terrains[i], pos, [0, 0, 0, 1], physicsClientId=cid)
            pb.changeDynamics(self.terrains[i], -1, lateralFriction=float(self.friction[i]), physicsClientId=cid)

    def _apply_dynamics_params(self, ids):
        # masses and principal moments (armature flywheels included) scale in place; a mass
        # change makes PyBullet recompute the inertia from the shape, so the moments follow it
        root = self.scene.robot.bodies[0].inertial
        for i in ids:
            cid, rid, s = self.clients[i], self.robots[i], float(self.mass_scale[i])
            for link, mass, moments in [(-1, root.mass, self._root_moments)] + [
                    (k, l.mass, l.moments) for k, l in enumerate(self._links)]:
                pb.changeDynamics(rid, link, mass=mass * s, physicsClientId=cid)
                pb.changeDynamics(rid, link, localInertiaDiagonal=list(np.asarray(moments) * s), physicsClientId=cid)

    # -- state -------------------------------------------------------------
    def _reset(self, ids, pos, quat, q, qd, lin_vel, ang_vel):
        for k, i in enumerate(ids):
            cid, rid = self.clients[i], self.robots[i]
            c = quat_to_matrix(quat[k]) @ self._root_com
            pb.resetBasePositionAndOrientation(
                rid, list(pos[k] + c), xyzw(quat_mul(quat[k], self._root_iquat)), physicsClientId=cid)
            pb.resetBaseVelocity(rid, list(lin_vel[k] + np.cross(ang_vel[k], c)), list(ang_vel[k]),
                                 physicsClientId=cid)
            for jn, j in enumerate(self.joint_index):
                pb.resetJointState(rid, j, q[k, jn], qd[k, jn], physicsClientId=cid)
        self._flags[ids] = False

    def _step(self, plan: ServoPlan) -> BatchState:
        refs = plan.rows_per_step()
        kp, kd, tmax = self.kp, self.kd, self.tau_max
        ai, joints = self.actuated_index, self.joint_index
        torque_joints, act_col, damp_col = self._torque_joints, self._act_col, self._damp_col
        for i in range(self.num_envs):
            cid, rid, tid = self.clients[i], self.robots[i], self.terrains[i]
            flags = self._flags[i]
            flags[:] = False
            for k in range(refs.shape[1]):
                if torque_joints:
                    js = pb.getJointStates(rid, joints, physicsClientId=cid)
                    qv = np.array([s[0] for s in js])
                    qdv = np.array([s[1] for s in js])
                    tau = np.zeros(len(torque_joints))
                    g = self.gain_scale[i]
                    tau[act_col] = pd_torque(refs[i, k], qv[ai], qdv[ai], kp * g, kd, tmax)
                    tau[damp_col] -= self._damping * qdv[self._damped]
                    pb.setJointMotorControlArray(rid, torque_joints, pb.TORQUE_CONTROL, forces=tau.tolist(),
                                                 physicsClientId=cid)
                pb.stepSimulation(physicsClientId=cid)
                self._contacts(cid, rid, tid, flags)
        return self.state()

    def _contacts(self, cid, rid, tid, flags):
        for c in pb.getContactPoints(bodyA=rid, physicsClientId=cid):
            if c[8] > CONTACT_DISTANCE:
                continue
            if c[2] == tid:
                link = c[3] + 1
                flags[0] |= link == 0
                flags[1] |= bool(self._link_nonskate[link])
            elif c[2] == rid:
                flags[2] = True

    def _base_frames(self, i):
        """Root body frame (quaternion, origin) from PyBullet's base inertial
        frame, and the origin's world velocity and the angular velocity."""
        cid, rid = self.clients[i], self.robots[i]
        p, q = pb.getBasePositionAndOrientation(rid, physicsClientId=cid)
        v, w = pb.getBaseVelocity(rid, physicsClientId=cid)
        quat = np.array(quat_mul(wxyz(q), self._root_iquat_conj))
        c = quat_to_matrix(quat) @ self._root_com
        w = np.array(w)
        return quat, np.array(p) - c, np.array(v) - np.cross(w, c), w

    def state(self) -> BatchState:
        """All environments' state, read from each client."""
        n, nj = self.num_envs, len(self.joint_names)
        pos, quat = np.zeros((n, 3)), np.zeros((n, 4))
        lv, av = np.zeros((n, 3)), np.zeros((n, 3))
        jp, jv = np.zeros((n, nj)), np.zeros((n, nj))
        for i in range(n):
            quat[i], pos[i], lv[i], av[i] = self._base_frames(i)
            if nj:
                js = pb.getJointStates(self.robots[i], self.joint_index, physicsClientId=self.clients[i])
                jp[i] = [s[0] for s in js]
                jv[i] = [s[1] for s in js]
        f = self._flags
        return BatchState(pos, quat, lv, av, jp, jv, f[:, 0].copy(), f[:, 1].copy(), f[:, 2].copy())

    # -- probes for tests and cross-checks ---------------------------------
    def ray_heights(self, env_id: int, xy: np.ndarray) -> np.ndarray:
        """Ground height under each (x, y) of env ``env_id`` by ``rayTestBatch`` (NaN off the terrain)."""
        i = self.env_index(env_id)
        cid = self.clients[i]
        pb.performCollisionDetection(physicsClientId=cid)  # bring AABBs up to date after resets
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        out = np.full(len(xy), np.nan)
        for s in range(0, len(xy), RAY_BATCH):
            chunk = xy[s:s + RAY_BATCH]
            hits = pb.rayTestBatch([[x, y, RAY_TOP] for x, y in chunk], [[x, y, -RAY_TOP] for x, y in chunk],
                                   physicsClientId=cid)
            for k, h in enumerate(hits):
                if h[0] == self.terrains[i]:
                    out[s + k] = h[3][2]
        return out

    def ground_contacts(self, env_id: int) -> list[str]:
        """Description bodies touching the terrain now (after the last physics step)."""
        i = self.env_index(env_id)
        names = [b.name for b in self.scene.robot.bodies]
        cps = pb.getContactPoints(bodyA=self.robots[i], bodyB=self.terrains[i], physicsClientId=self.clients[i])
        return sorted({names[self._link_body[c[3] + 1]] for c in cps if c[8] <= CONTACT_DISTANCE})

    def mass_properties(self):
        """Per body: (mass, COM inertia in the body frame) as PyBullet holds them."""
        cid, rid = self.clients[0], self.robots[0]
        out = {}
        for b in self.scene.robot.bodies:
            info = pb.getDynamicsInfo(rid, self._body_link[b.name], physicsClientId=cid)
            R = quat_to_matrix(wxyz(info[4]))
            out[b.name] = (float(info[0]), R @ np.diag(info[2]) @ R.T)
        return out

    def body_frame(self, env_id: int, name: str) -> tuple[np.ndarray, np.ndarray]:
        """World (R, origin) of a description body's frame."""
        i = self.env_index(env_id)
        link = self._body_link[name]
        if link < 0:
            q, p, _, _ = self._base_frames(i)
            return quat_to_matrix(q), p
        # getLinkState reports in single precision (about 1e-7 m); renormalise the quaternion
        ls = pb.getLinkState(self.robots[i], link, computeForwardKinematics=True,
                             physicsClientId=self.clients[i])
        q = wxyz(ls[5])
        return quat_to_matrix(q / np.linalg.norm(q)), np.array(ls[4])

    def site_poses(self, env_id: int, names) -> list[tuple[np.ndarray, np.ndarray]]:
        """World (R, p) of each named site of env ``env_id``."""
        sites = {s.name: (b.name, s) for b in self.scene.robot.bodies for s in b.sites}
        out = []
        for n in self._site_names(names):
            body, s = sites[n]
            R, p = self.body_frame(env_id, body)
            out.append((R @ quat_to_matrix(s.quat), p + R @ np.array(s.pos)))
        return out

    def engine_snapshot(self) -> list[bytes]:
        """Each client's Bullet world as ``saveBullet`` bytes: with the state of
        :meth:`get_physics_state` it also holds the contact solver's warm start, so a rebuilt
        batch that loads it (:meth:`restore_engine_snapshot`) continues bit for bit. About
        50 kB per env; pickled Gymnasium envs carry it, checkpoints do not."""
        with tempfile.TemporaryDirectory() as tmp:  # saveBullet only writes to a file
            paths = [Path(tmp, f"{k}.bullet") for k in range(self.num_envs)]
            for cid, path in zip(self.clients, paths):
                pb.saveBullet(str(path), physicsClientId=cid)
            return [path.read_bytes() for path in paths]

    def restore_engine_snapshot(self, worlds: list[bytes]) -> None:
        """Load :meth:`engine_snapshot`'s worlds into this batch's clients (a batch of the same
        scene and size, after :meth:`set_physics_state`)."""
        if len(worlds) != self.num_envs:
            raise SimulationError(f"engine snapshot holds {len(worlds)} worlds for {self.num_envs} envs")
        with tempfile.TemporaryDirectory() as tmp:  # a scratch file for restoreState to read, then gone
            for k, (cid, world) in enumerate(zip(self.clients, worlds)):
                path = Path(tmp, f"{k}.bullet")
                path.write_bytes(world)
                pb.restoreState(fileName=str(path), physicsClientId=cid)

    def close(self):
        """Disconnect every client."""
        for cid in self.clients:
            try:
                pb.disconnect(physicsClientId=cid)
            except pb.error:
                pass
        self.clients = []
