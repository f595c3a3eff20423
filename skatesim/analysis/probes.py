"""What a backend can say about the wheels beyond ``BatchState``: ground loads and slip.

Loads come from the engine's contact solution after the last physics step of a control
step (MuJoCo: ``mj_contactForce`` on the forward-computed data; PyBullet: the normal force
of ``getContactPoints``); an engine without a probe here (Warp) gives NaN. Slip is
kinematic and engine-free: the velocity of the wheel's lowest rim point from the state
(base motion, the limb's forward kinematics, the wheel's spin).
"""
from __future__ import annotations

import numpy as np

from skatesim.backends.base import Backend
from skatesim.backends.servo import BatchState
from skatesim.description import Robot
from skatesim.kinematics import ForwardKinematics
from skatesim.rotations import rotate


def wheel_loads(sim: Backend, env_id: int = 0) -> np.ndarray:
    """Ground normal force on each skate wheel (4,) in N, NaN where the engine has no probe."""
    robot = sim.scene.robot
    probe = _LOAD_PROBES.get(sim.name)
    return probe(sim, env_id, robot) if probe else np.full(len(robot.skate_bodies), np.nan)


def _mujoco_loads(sim, env_id: int, robot: Robot) -> np.ndarray:
    import mujoco

    i = sim.env_index(env_id)
    d, m = sim.data_for(i), sim.models[i]
    # the full-physics state holds no controls: without the servo references the forward
    # pass would compute the actuators' forces (and so the contact forces) for ctrl = 0
    d.ctrl[:] = sim.references[i]
    mujoco.mj_forward(m, d)
    terrain = sim.compiled.terrain_geom_id
    wheel_geoms = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g.name): k
                   for k, b in enumerate(robot.skate_bodies)
                   for g in next(x for x in robot.bodies if x.name == b).geoms}
    out = np.zeros(len(robot.skate_bodies))
    f = np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        pair = {int(c.geom1), int(c.geom2)}
        if terrain not in pair:
            continue
        other = (pair - {terrain}).pop() if len(pair) == 2 else terrain
        if other in wheel_geoms:
            mujoco.mj_contactForce(m, d, i, f)
            out[wheel_geoms[other]] += f[0]
    return out


def _pybullet_loads(sim, env_id: int, robot: Robot) -> np.ndarray:
    import pybullet as pb

    i = sim.env_index(env_id)
    centres = np.array([p for _, p in sim.site_poses(i, robot.skate_sites)])
    out = np.zeros(len(robot.skate_sites))
    for c in pb.getContactPoints(bodyA=sim.robots[i], bodyB=sim.terrains[i], physicsClientId=sim.clients[i]):
        # a wheel's contact lies one radius from its centre; anything else is not a wheel's
        dist = np.linalg.norm(centres - np.array(c[5]), axis=1)
        k = int(np.argmin(dist))
        if dist[k] < 0.2:
            out[k] += c[9]
    return out


class WheelKinematics:
    """Per skate: the wheel joint's column in the state, its spin sign about the site's y
    axis (the axle, pointing to body +y) and the wheel radius, all from the description."""

    def __init__(self, robot: Robot):
        self.robot = robot
        self.fk = ForwardKinematics(robot)
        names = robot.joint_names
        bodies = {b.name: b for b in robot.bodies}
        self.wheel_col = np.array([names.index(bodies[b].joints[0].name) for b in robot.skate_bodies])
        self.radius = np.array([bodies[b].geoms[0].size[0] for b in robot.skate_bodies])
        q0 = robot.default_joint_vector()
        poses = self.fk.bodies(q0)
        sign = []
        for s, b in zip(robot.skate_sites, robot.skate_bodies):
            Rs, _ = self.fk.site(q0, s, poses)
            sign.append(np.sign(poses[b][0][:, 2] @ Rs[:, 1]))
        self.spin_sign = np.array(sign)

    def slip(self, state: BatchState) -> np.ndarray:
        """(N, 4, 2): the velocity of each wheel's lowest rim point (the contact on flat
        ground) along the rolling direction and along the axle, both horizontal, m/s, world
        frame: zero for a wheel that rolls without slipping."""
        h = 1e-5
        q, qd = state.joint_pos, state.joint_vel
        out = np.zeros(q.shape[:1] + (len(self.robot.skate_sites), 2))
        lo, hi = self.fk.bodies(q - h * qd), self.fk.bodies(q + h * qd)
        mid = self.fk.bodies(q)
        down = np.array([0.0, 0.0, -1.0])
        for k, s in enumerate(self.robot.skate_sites):
            R, p = self.fk.site(q, s, mid)
            (Rm, pm), (Rp, pp) = self.fk.site(q - h * qd, s, lo), self.fk.site(q + h * qd, s, hi)
            W = (Rp - Rm) / (2 * h) @ np.swapaxes(R, -1, -2)
            w_rel = 0.5 * np.stack([W[..., 2, 1] - W[..., 1, 2], W[..., 0, 2] - W[..., 2, 0],
                                    W[..., 1, 0] - W[..., 0, 1]], axis=-1)
            v = (state.base_lin_vel + np.cross(state.base_ang_vel, rotate(state.base_quat, p))
                 + rotate(state.base_quat, (pp - pm) / (2 * h)))
            axle = rotate(state.base_quat, R[..., :, 1])
            spin = (state.base_ang_vel + rotate(state.base_quat, w_rel)
                    + (self.spin_sign[k] * qd[:, self.wheel_col[k]])[:, None] * axle)
            rim = v + np.cross(spin, self.radius[k] * down)
            out[:, k, 0] = np.sum(rim * _horizontal(rotate(state.base_quat, R[..., :, 0])), axis=-1)
            out[:, k, 1] = np.sum(rim * _horizontal(axle), axis=-1)
        return out


# the engines whose contact forces these probes can read, by engine name
_LOAD_PROBES = {"mujoco": _mujoco_loads, "pybullet": _pybullet_loads}



def _horizontal(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a[..., 2] = 0.0
    return a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-12)
