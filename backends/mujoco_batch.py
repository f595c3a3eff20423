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

from skatesim.backends.base import Backend, SimulationError
from skatesim.backends.servo import BatchState, ServoPlan
from skatesim.backends.mujoco_compile import batch_state, compile_scene, mass_table, place_terrain
from skatesim.description import Scene
from skatesim.rotations import rotate_inverse

_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
# the warnings MuJoCo raises when it resets an unstable state itself
_BAD_STATE_WARNINGS = ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC")


class MujocoBatch(Backend):
    """N MuJoCo model copies stepped together by ``mujoco.rollout`` on ``num_threads`` threads."""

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
        self._engine_reset = np.zeros(self.num_envs, dtype=bool)
        self._engine_warnings: dict[int, dict[str, int]] = {}  # env -> MuJoCo's counts, last step
        self._apply_terrain_params(np.arange(self.num_envs))
        self.reset()

    # -- terrain parameters live in each env's model copy ------------------
    def _apply_terrain_params(self, ids):
        c = self.compiled
        for i in ids:
            m = self.models[i]
            m.geom_friction[c.terrain_geom_id, 0] = self.friction[i]
            place_terrain(m, c, self.shift[i], self.amplitude_scale[i])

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

    def _step(self, plan: ServoPlan) -> BatchState:
        refs = plan.rows_per_step()
        n, nstep = self.num_envs, refs.shape[1]
        self._pre_step_state = self._state.copy()
        if self._out_state is None or self._out_state.shape[1] != nstep:
            self._out_state = np.empty((n, nstep, self.nstate))
            self._out_sens = np.empty((n, nstep, self.model.nsensordata))
        t0 = self._state[:, 0].copy()
        mj_rollout_state, sens = self._pool.rollout(
            self.models, self.datas, self._state, np.ascontiguousarray(refs),
            state=self._out_state, sensordata=self._out_sens)
        self._state[:] = mj_rollout_state[:, -1]
        # mj_checkPos/Vel/Acc meet a NaN, Inf or huge value, warn (mjWARN_BADQPOS,
        # _BADQVEL, _BADQACC), reset that copy with mj_resetData (time back to 0)
        # and rollout ends its trajectory there: an env whose clock did not advance
        # by nstep * dt was reset by MuJoCo. Rollout keeps no per-env warning
        # counters, so the clock is read here and the warnings are recounted on
        # a replay of the env's step (only when it happened).
        self._engine_reset = np.abs(self._state[:, 0] - (t0 + nstep * self.model.opt.timestep)) \
            > 0.5 * self.model.opt.timestep
        if self._engine_reset.any():
            self._engine_warnings = {int(i): self._replay_warnings(i, refs[i], start)
                                     for i, start in zip(np.flatnonzero(self._engine_reset),
                                                         self._pre_step_state[self._engine_reset])}
        self._sensors = sens.max(axis=1)
        return self.state()

    def state(self) -> BatchState:
        """All environments' state, read from the full-physics state vectors."""
        s = self._state
        qpos = s[:, 1:1 + self._nq]
        qvel = s[:, 1 + self._nq:1 + self._nq + self._nv]
        return batch_state(self.compiled, qpos, qvel, self._sensors)

    def data_for(self, env_id: int) -> mujoco.MjData:
        """An MjData holding environment ``env_id``'s current state (forward-computed)."""
        i = self.env_index(env_id)
        d = mujoco.MjData(self.models[i])
        mujoco.mj_setState(self.models[i], d, self._state[i], _FULL)
        mujoco.mj_forward(self.models[i], d)
        return d

    # -- probes for tests and cross-checks ---------------------------------
    def ray_heights(self, env_id: int, xy: np.ndarray) -> np.ndarray:
        """Ground height under each (x, y) of env ``env_id`` by ``mj_ray`` (NaN off the terrain)."""
        m = self.models[self.env_index(env_id)]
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
        """Per body: (mass, COM inertia in the body frame) from the compiled model."""
        m = self.model
        return mass_table(self.scene.robot, m, m.body_mass, m.body_inertia, m.body_iquat)

    def site_poses(self, env_id: int, names) -> list[tuple[np.ndarray, np.ndarray]]:
        """World (R, p) of each named site of env ``env_id``."""
        names = self._site_names(names)
        d = self.data_for(env_id)
        return [(d.site(n).xmat.reshape(3, 3).copy(), d.site(n).xpos.copy()) for n in names]

    def engine_resets(self) -> np.ndarray:
        """(N,) bool: environments MuJoCo reset itself in the last step (bad qpos/qvel/qacc)."""
        return self._engine_reset.copy()

    def _replay_warnings(self, env_id: int, refs: np.ndarray, start: np.ndarray) -> dict[str, int]:
        """MuJoCo's own warning counters for env ``env_id``'s last step, replayed
        from its start state in a scratch MjData (mjData.warning[mjWARN_BAD*])."""
        m, d = self.models[env_id], mujoco.MjData(self.models[env_id])
        mujoco.mj_setState(m, d, start, _FULL)
        for ctrl in refs:
            d.ctrl[:] = ctrl
            mujoco.mj_step(m, d)
        counts = {w: int(d.warning[getattr(mujoco.mjtWarning, w)].number) for w in _BAD_STATE_WARNINGS}
        return {w: c for w, c in counts.items() if c}

    def get_physics_state(self) -> dict:
        """MuJoCo's full physics state and sensor flags per environment: restoring is exact."""
        return {"mj_state": self._state.copy(), "sensors": self._sensors.copy(),
                "references": self.references.copy(), "friction": self.friction.copy(),
                "shift": self.shift.copy(), "amplitude_scale": self.amplitude_scale.copy()}

    def set_physics_state(self, saved: dict) -> None:
        """Put back what :meth:`get_physics_state` returned."""
        self.set_terrain_params(None, friction=saved["friction"], shift=saved["shift"],
                                amplitude_scale=saved["amplitude_scale"])
        self._state[:] = saved["mj_state"]
        self._sensors[:] = saved["sensors"]
        self.references[:] = saved["references"]

    def close(self):
        """Stop the rollout thread pool."""
        if self._pool is not None:
            self._pool.close()
            self._pool = None

