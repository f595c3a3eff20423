"""MuJoCo batch: N model copies stepped by ``mujoco.rollout`` on native threads.

One compiled model is copied per environment; each copy carries that
environment's terrain friction, shift and amplitude (they live in mjModel), so
nothing is recompiled per environment. The canonical per-environment state is
MuJoCo's full-physics state vector, kept in one (N, nstate) array.
"""
from __future__ import annotations

import copy
import os

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from skatesim.backends.base import Backend, BatchState, SimulationError
from skatesim.backends.mujoco_compile import compile_scene
from skatesim.description import Scene
from skatesim.rotations import rotate, rotate_inverse

_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS


class MujocoBatch(Backend):
    name = "mujoco"

    def __init__(self, scene: Scene, num_envs: int, num_threads: int | None = None):
        super().__init__(scene, num_envs)
        self.compiled = compile_scene(scene)
        base = self.compiled.model
        self.model = base
        self.models = [copy.deepcopy(base) for _ in range(self.num_envs)]
        self.num_threads = int(num_threads or min(os.cpu_count() or 1, self.num_envs))
        if self.num_threads < 1:
            raise SimulationError(f"num_threads must be >= 1, got {num_threads}")
        self.datas = [mujoco.MjData(base) for _ in range(self.num_threads)]
        self._scratch = mujoco.MjData(base)
        self._pool = mj_rollout.Rollout(nthread=self.num_threads if self.num_threads > 1 else 0)
        self.nstate = mujoco.mj_stateSize(base, _FULL)
        self._nq, self._nv = base.nq, base.nv
        self._state = np.zeros((self.num_envs, self.nstate))
        self._sensors = np.zeros((self.num_envs, base.nsensordata))
        self._ctrl_buf = None
        self._out_state = None
        self._out_sens = None
        self._apply_terrain_params(np.arange(self.num_envs))
        self.reset()

    # -- terrain parameters live in each env's model copy ------------------
    def _apply_terrain_params(self, ids):
        c = self.compiled
        for i in ids:
            m = self.models[i]
            m.geom_friction[c.terrain_geom_id, 0] = self.friction[i]
            pos = c.terrain_pos0.copy()
            pos[:2] += self.shift[i]
            if c.hfield_id >= 0:
                s = self.amplitude_scale[i]
                m.hfield_size[c.hfield_id, 2] = max(c.hfield_elevation * s, 1e-9)
                pos[2] = c.hfield_zmin * s
            m.geom_pos[c.terrain_geom_id] = pos

    def _apply_dynamics_params(self, ids):
        # the masses and gains live in each env's model copy too; mj_setConst redoes
        # what the compiler derived from the masses (the solver's inverse weights)
        base = self.model
        for i in ids:
            m, s, g = self.models[i], self.mass_scale[i], self.gain_scale[i]
            m.body_mass[:] = base.body_mass * s
            m.body_inertia[:] = base.body_inertia * s
            m.dof_armature[:] = base.dof_armature * s
            m.actuator_gainprm[:, 0] = base.actuator_gainprm[:, 0] * g
            m.actuator_biasprm[:, 1] = base.actuator_biasprm[:, 1] * g
            mujoco.mj_setConst(m, mujoco.MjData(m))

    # -- state -------------------------------------------------------------
    def _reset(self, ids, pos, quat, q, qd, lin_vel, ang_vel):
        c, d = self.compiled, self._scratch
        for k, i in enumerate(ids):
            mujoco.mj_resetData(self.model, d)
            d.qpos[:3], d.qpos[3:7] = pos[k], quat[k]
            d.qpos[c.qpos_index] = q[k]
            d.qvel[:3] = lin_vel[k]
            # MuJoCo's free-joint angular velocity is in the body frame
            d.qvel[3:6] = rotate_inverse(quat[k:k + 1], ang_vel[k:k + 1])[0]
            d.qvel[c.qvel_index] = qd[k]
            state = np.empty(self.nstate)
            mujoco.mj_getState(self.model, d, state, _FULL)
            self._state[i] = state
        self._sensors[ids] = 0.0

    def _step(self, refs: np.ndarray) -> BatchState:
        n, nstep = self.num_envs, refs.shape[1]
        if self._out_state is None or self._out_state.shape[1] != nstep:
            self._out_state = np.empty((n, nstep, self.nstate))
            self._out_sens = np.empty((n, nstep, self.model.nsensordata))
        mj_rollout_state, sens = self._pool.rollout(
            self.models, self.datas, self._state, np.ascontiguousarray(refs),
            state=self._out_state, sensordata=self._out_sens)
        self._state[:] = mj_rollout_state[:, -1]
        self._sensors = sens.max(axis=1)
        return self.state()

    def state(self) -> BatchState:
        c = self.compiled
        s = self._state
        qpos = s[:, 1:1 + self._nq]
        qvel = s[:, 1 + self._nq:1 + self._nq + self._nv]
        quat = qpos[:, 3:7]
        sens = self._sensors
        return BatchState(
            base_pos=qpos[:, :3].copy(),
            base_quat=quat.copy(),
            base_lin_vel=qvel[:, :3].copy(),
            base_ang_vel=rotate(quat, qvel[:, 3:6]),
            joint_pos=qpos[:, c.qpos_index],
            joint_vel=qvel[:, c.qvel_index],
            torso_contact=sens[:, c.sensor_torso] > 0,
            nonskate_contact=(sens[:, c.sensor_nonskate] > 0).any(axis=1),
            self_contact=sens[:, c.sensor_self] > 0,
        )

    def data_for(self, env_id: int) -> mujoco.MjData:
        """An MjData holding environment ``env_id``'s current state (forward-computed)."""
        d = mujoco.MjData(self.models[env_id])
        mujoco.mj_setState(self.models[env_id], d, self._state[env_id], _FULL)
        mujoco.mj_forward(self.models[env_id], d)
        return d

    # -- probes for tests and cross-checks ---------------------------------
    def ray_heights(self, env_id: int, xy: np.ndarray) -> np.ndarray:
        m = self.models[env_id]
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        out = np.empty(len(xy))
        geomid = np.zeros(1, dtype=np.int32)
        top = 50.0
        tid = self.compiled.terrain_geom_id
        for k, (x, y) in enumerate(xy):
            dist = mujoco.mj_ray(m, d, np.array([x, y, top]), np.array([0.0, 0.0, -1.0]),
                                 None, 1, -1, geomid)
            if dist < 0 or geomid[0] != tid:
                out[k] = np.nan
            else:
                out[k] = top - dist
        return out

    def mass_properties(self):
        m = self.model
        out = {}
        for b in self.scene.robot.bodies:
            bid = m.body(b.name).id
            R = np.empty(9)
            mujoco.mju_quat2Mat(R, m.body_iquat[bid])
            R = R.reshape(3, 3)
            out[b.name] = (float(m.body_mass[bid]), R @ np.diag(m.body_inertia[bid]) @ R.T)
        return out

    def site_poses(self, env_id: int, names) -> list[tuple[np.ndarray, np.ndarray]]:
        d = self.data_for(env_id)
        return [(d.site(n).xmat.reshape(3, 3).copy(), d.site(n).xpos.copy()) for n in names]

    def close(self):
        if self._pool is not None:
            self._pool.close()
            self._pool = None

