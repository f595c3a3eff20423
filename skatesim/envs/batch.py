"""N skating environments over one backend batch: the numpy core of every interface.

One control step: actions -> action space (references, IK) -> backend (holds the
targets for ``decimation`` physics steps) -> task (reward, success) ->
termination, divergence guard, auto-reset of finished environments ->
observations. Plain numpy in and out; the rsl_rl and Gymnasium interfaces wrap
this. No simulator is imported here: the backend is chosen by name.
"""
from __future__ import annotations

import logging

import numpy as np

from skatesim.action_spaces import JointActions, SkateActions
from skatesim.ik import SkateBox
from skatesim.backends.base import BatchState, make_backend
from skatesim.description import Scene, Terrain
from skatesim.envs.config import EnvConfig
from skatesim.envs.observations import ObservationLayout
from skatesim.kinematics import ForwardKinematics
from skatesim.robots import load_robot
from skatesim.systems import ROBOT_OF_SYSTEM
from skatesim.tasks import fallen, make_task

log = logging.getLogger("skatesim.env")


def build_terrain(cfg: EnvConfig) -> Terrain:
    from skatesim.terrain import sinusoid_heightfield

    amp_hi = cfg.terrain_amplitude_range[1] if cfg.terrain_amplitude_range else cfg.terrain_amplitude
    if amp_hi <= 0:
        return Terrain(friction=cfg.friction_range[0])
    # compiled at the configured amplitude (or 1 m if it is 0 and a range is set); per-episode
    # amplitudes are scale factors on it
    amp = cfg.terrain_amplitude if cfg.terrain_amplitude > 0 else 1.0
    return sinusoid_heightfield(amp, period=cfg.terrain_period, seed=cfg.terrain_seed,
                                friction=cfg.friction_range[0])


class SkateBatchEnv:
    """``num_envs`` environments of one task, system and backend."""

    def __init__(self, cfg: EnvConfig, terrain: Terrain | None = None, auto_reset: bool = True):
        self.cfg = cfg
        # rsl_rl resets finished envs inside step; Gymnasium leaves that to the caller
        self.auto_reset = auto_reset
        self.num_envs = n = cfg.num_envs
        self.robot = load_robot(ROBOT_OF_SYSTEM[cfg.system])
        self.terrain = terrain if terrain is not None else build_terrain(cfg)
        self.scene = Scene(self.robot, terrain=self.terrain, dt=cfg.dt, decimation=cfg.decimation)
        self.control_dt = self.scene.control_dt
        self.fk = ForwardKinematics(self.robot)
        self.nominal_skates = self.fk.skate_states(self.robot.default_joint_vector())
        self._chain = self._chain_kinematics()
        self.task = make_task(cfg.task, control_dt=self.control_dt, **(
            {"goal": cfg.goal, "success_radius": cfg.success_radius,
             "goal_z": self.robot.standing_height} if cfg.task == "skate-to-goal" else {}))
        self.actions = self._make_action_space()
        self.num_actions = self.actions.num_actions
        self.layout = ObservationLayout.for_system(cfg.system, self.robot, self.task.obs_names)
        self.num_obs = self.layout.size
        self.max_episode_length = cfg.episode_length
        self.rng = np.random.default_rng(cfg.seed)
        kwargs = {"num_threads": cfg.num_threads} if cfg.backend == "mujoco" and cfg.num_threads else {}
        self.sim = make_backend(cfg.backend, self.scene, n, workers=cfg.num_workers, **kwargs)
        if (cfg.mass_scale, cfg.gain_scale) != (1.0, 1.0):  # the defaults leave the compiled batch as it is
            self.sim.set_dynamics_params(mass_scale=cfg.mass_scale, gain_scale=cfg.gain_scale)
        self.episode_length = np.zeros(n, dtype=np.int64)
        self.episode_return = np.zeros(n)
        self.divergence_count = 0
        self.state: BatchState = self.sim.state()
        self.reset_envs(np.arange(n))

    # -- construction ------------------------------------------------------
    def _chain_kinematics(self):
        from skatesim.ik import SkateKinematics

        try:
            return SkateKinematics(self.robot)
        except ValueError:  # not all-hinge chains (the simple system): generic FK
            return None

    def _make_action_space(self):
        cfg, n = self.cfg, self.num_envs
        if cfg.system == "fs-js":
            return JointActions(self.robot, n, eps=cfg.eps_joint)
        box = SkateBox((0.0, -cfg.box_y, 0.0, -cfg.box_phi), (0.0, cfg.box_y, 0.0, cfg.box_phi),
                       (0.01, cfg.eps_y, 0.01, cfg.eps_phi))
        if cfg.system == "ss":
            return SkateActions(self.robot, n, box)
        from skatesim.ik import make_ik

        ik = make_ik(self.robot, cfg.ik_mode, box=box)
        return SkateActions(self.robot, n, box, ik=ik, nominal=self.nominal_skates)

    # -- reset ---------------------------------------------------------------
    def _spawn_height(self, shift: np.ndarray, scale: np.ndarray) -> np.ndarray:
        """Base height that puts the highest wheel just on the (shifted, scaled) terrain."""
        if self.terrain.is_flat:
            return np.full(len(shift), self.robot.standing_height)
        from skatesim.terrain import interpolate_height

        xy = self.nominal_skates[None, :, :2]  # (1, 4, 2) at the origin, heading +x
        h = interpolate_height(self.terrain, xy[..., 0] - shift[:, None, 0], xy[..., 1] - shift[:, None, 1])
        h = np.nan_to_num(h) * scale[:, None]
        return h.max(axis=1) + self.robot.standing_height + 0.01

    def reset_envs(self, ids: np.ndarray) -> None:
        """Start new episodes in ``ids`` with freshly drawn randomisation."""
        ids = np.asarray(ids, dtype=int)
        if ids.size == 0:
            return
        cfg, k, rng = self.cfg, len(ids), self.rng
        friction = rng.uniform(*cfg.friction_range, size=k)
        if self.terrain.is_flat:
            shift, scale = np.zeros((k, 2)), np.ones(k)
        else:
            shift = rng.uniform(*cfg.shift_range, size=(k, 2))
            if cfg.terrain_amplitude_range is not None:
                base = cfg.terrain_amplitude if cfg.terrain_amplitude > 0 else 1.0
                scale = rng.uniform(*cfg.terrain_amplitude_range, size=k) / base
            else:
                scale = np.ones(k)
        self.sim.set_terrain_params(ids, friction=friction, shift=shift, amplitude_scale=scale)
        pos = np.zeros((k, 3))
        pos[:, 2] = self._spawn_height(shift, scale)
        nj = len(self.robot.joint_names)
        q = np.tile(self.robot.default_joint_vector(), (k, 1))
        qd = np.zeros((k, nj))
        act = self.sim.actuated_index
        q[:, act] += rng.uniform(-cfg.init_joint_noise, cfg.init_joint_noise, size=(k, len(act)))
        qd[:, act] += rng.uniform(-cfg.init_velocity_noise, cfg.init_velocity_noise, size=(k, len(act)))
        self.sim.reset(ids, base_pos=pos, joint_pos=q, joint_vel=qd)
        self.actions.reset(ids)
        # the servo targets restart at the action space's start references
        self.sim.references[ids] = self.actions.targets()[ids]
        self.episode_length[ids] = 0
        self.episode_return[ids] = 0.0
        fresh = self.sim.state()
        for f in BatchState.__dataclass_fields__:
            getattr(self.state, f)[ids] = getattr(fresh, f)[ids]
        self.task.reset(ids, self.state.base_pos[ids])

    def reset(self, seed: int | None = None) -> np.ndarray:
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.reset_envs(np.arange(self.num_envs))
        return self.observe()

    # -- observation ---------------------------------------------------------
    def skate_states(self, state: BatchState) -> tuple[np.ndarray, np.ndarray]:
        """Skate (x, y, z, phi) in the body frame and their rates, by forward
        kinematics of the description. Hinge chains (the full robot) use the IK
        module's chain kinematics and its Jacobian; other chains (the simple
        system's slides) a central difference along the joint velocity."""
        q, qd = state.joint_pos, state.joint_vel
        if self._chain is not None:
            kin = self._chain
            act = self.sim.actuated_index
            R, p, J = kin.jacobian(kin.limb_q(q[:, act]))
            twist = (J @ kin.limb_q(qd[:, act])[..., None])[..., 0]  # (N, 4, 6): v, omega
            c, s_ = R[..., 0, 0], R[..., 1, 0]
            w = twist[..., 3:]
            dphi = w[..., 2] - R[..., 2, 0] * (w[..., 0] * c + w[..., 1] * s_) / (c * c + s_ * s_)
            states = np.concatenate([p, np.arctan2(s_, c)[..., None]], axis=-1)
            return states, np.concatenate([twist[..., :3], dphi[..., None]], axis=-1)
        h = 1e-5
        both = self.fk.skate_states(np.stack([q - h * qd, q + h * qd]))
        return 0.5 * (both[0] + both[1]), (both[1] - both[0]) / (2 * h)

    def observe(self) -> np.ndarray:
        s = self.state
        parts = [s.base_pos, s.base_quat, s.base_lin_vel, s.base_ang_vel]
        if self.cfg.system == "fs-js":
            act = self.sim.actuated_index
            parts += [s.joint_pos[:, act], s.joint_vel[:, act]]
        else:
            skates, rates = self.skate_states(s)
            parts += [skates.reshape(self.num_envs, -1), rates.reshape(self.num_envs, -1)]
        parts.append(self.task.observe(s.base_pos, s.base_quat))
        return np.concatenate(parts, axis=1).astype(np.float32)

    # -- step ----------------------------------------------------------------
    def _diverged(self, s: BatchState) -> np.ndarray:
        finite = np.ones(self.num_envs, dtype=bool)
        for a in (s.base_pos, s.base_quat, s.base_lin_vel, s.base_ang_vel, s.joint_pos, s.joint_vel):
            finite &= np.isfinite(a).all(axis=1)
        with np.errstate(invalid="ignore"):
            fast = (np.linalg.norm(np.nan_to_num(s.base_lin_vel, nan=np.inf), axis=1) > self.cfg.max_base_speed) | (
                np.abs(np.nan_to_num(s.joint_vel[:, self.sim.actuated_index], nan=np.inf)).max(axis=1)
                > self.cfg.max_joint_speed)
        return ~finite | fast

    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Returns (obs, reward, terminated, truncated, info); finished envs are reset
        and ``obs`` is already the first observation of their next episode."""
        return self.step_targets(self.actions.apply(actions))

    def step_targets(self, targets: np.ndarray):
        """One control step with servo targets given directly (the open-loop gait
        bypasses the action lattice this way); otherwise as :meth:`step`."""
        prev_pos = self.state.base_pos.copy()
        s = self.sim.step(targets)
        self.state = s
        diverged = self._diverged(s)
        reward = np.where(diverged, 0.0, self.task.reward(prev_pos, s.base_pos))
        success = self.task.success(s.base_pos) & ~diverged
        fell = fallen(s.torso_contact, s.base_quat)
        if self.cfg.system == "fs-js":
            fell |= s.self_contact | s.nonskate_contact
        terminated = fell | success | diverged
        self.episode_length += 1
        self.episode_return += reward
        truncated = (self.episode_length >= self.max_episode_length) & ~terminated
        done = terminated | truncated
        info = {"success": success, "fell": fell & ~diverged, "diverged": diverged,
                "time_out": truncated}
        if done.any():
            ids = np.flatnonzero(done)
            info["episodes"] = {
                "ids": ids, "return": self.episode_return[ids].copy(), "length": self.episode_length[ids].copy(),
                "success": success[ids].copy(), "end_pos": s.base_pos[ids].copy(),
                "fell": fell[ids].copy(), "diverged": diverged[ids].copy()}
            if diverged.any():
                self.divergence_count += int(diverged.sum())
                log.warning("diverged simulation reset in env(s) %s (total %d)",
                            np.flatnonzero(diverged).tolist(), self.divergence_count)
            if self.auto_reset or diverged.any():
                self.reset_envs(ids if self.auto_reset else np.flatnonzero(diverged))
        return self.observe(), reward, terminated, truncated, info

    def close(self) -> None:
        self.sim.close()
