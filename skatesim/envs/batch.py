"""N skating environments over one backend batch: the numpy core of every interface.

One control step: actions -> action space (references, IK) -> backend (holds the
targets for ``decimation`` physics steps) -> task (reward, success) ->
termination, divergence guard, auto-reset of finished environments ->
observations. The rsl_rl and Gymnasium interfaces wrap this. No simulator is
imported here: the backend is chosen by name, and the system (``cfg.system_spec``) and the
task (``cfg.task_type``) say what differs between systems and tasks.

The per-step array work runs in one array namespace ``xp`` (``skatesim/arrays.py``),
chosen once at construction: numpy (the default; arrays in and out are numpy) or
torch on the simulation's device (``arrays="torch"``: the physics state, action
references, the IK (table, or live solves with their warm starts), observations,
rewards and episode counters are tensors there). What stays on the host either way:
the randomisation draws and the backend calls of a reset (ids of finished envs come to the host once per step
in which any env finished), a CPU engine's reference slew (Warp slews on its device, from targets
and references that stay there), and ``get_state``/``set_state`` (numpy, so checkpoints are the
same on both).
"""
from __future__ import annotations

import logging

import numpy as np

from skatesim.action_spaces import ActionError, JointActions
from skatesim.arrays import ARRAYS, NUMPY, torch_namespace
from skatesim.backends.engines import make_backend
from skatesim.backends.servo import BatchState
from skatesim.description import Scene, Terrain
from skatesim.envs.config import EnvConfig
from skatesim.envs.episodes import EpisodeDraws, build_terrain
from skatesim.envs.observations import ObservationLayout
from skatesim.envs.stepinfo import StepInfo
from skatesim.ik import SkateKinematics
from skatesim.kinematics import ForwardKinematics
from skatesim.robots import load_robot
from skatesim.tasks import fallen

__all__ = ["SkateBatchEnv", "build_terrain"]

log = logging.getLogger("skatesim.env")


class SkateBatchEnv(EpisodeDraws):
    """``num_envs`` environments of one task, system and backend.

    ``arrays`` picks the namespace of the per-step arrays: ``"numpy"`` (default) or
    ``"torch"`` (tensors on the Warp backend's device, or CPU tensors over the CPU
    engines); ``xp`` is that namespace. Every IK mode runs there: the table's lookup,
    and the live modes' (``ik_mode='function'``, ``'cache'``) batched Newton solves,
    warm starts and memo."""

    def __init__(self, cfg: EnvConfig, terrain: Terrain | None = None, auto_reset: bool = True,
                 arrays: str = "numpy"):
        if arrays not in ARRAYS:
            raise ValueError(f"SkateBatchEnv: arrays = {arrays!r} must be one of {ARRAYS}")
        self.cfg = cfg
        # rsl_rl resets finished envs inside step; Gymnasium leaves that to the caller
        self.auto_reset = auto_reset
        self.num_envs = n = cfg.num_envs
        self.system = cfg.system_spec
        self.robot = load_robot(self.system.robot)
        self.terrain = terrain if terrain is not None else build_terrain(cfg)
        self.scene = Scene(self.robot, terrain=self.terrain, dt=cfg.dt, decimation=cfg.decimation)
        self.control_dt = self.scene.control_dt
        self.fk = ForwardKinematics(self.robot)
        self.nominal_skates = self.fk.skate_states(self.robot.default_joint_vector())
        self._chain = self._chain_kinematics()
        self.task = cfg.task_type.from_settings(cfg, self.control_dt, self.robot.standing_height)
        self.layout = ObservationLayout.of(self.system, self.robot, self.task.obs_names,
                                           height_scan=cfg.height_scan_radius > 0)
        self.num_obs = self.layout.size
        self.max_episode_length = cfg.episode_length
        self.rng = np.random.default_rng(cfg.seed)
        # one generator per env instead of the shared ``rng`` (Gymnasium's vector env
        # seeds each env like a lone one); None: all envs draw from ``rng``
        self.env_rngs: list[np.random.Generator] | None = None
        self.sim = make_backend(cfg.backend, self.scene, n, options=cfg.engine_options())
        if (cfg.mass_scale, cfg.gain_scale) != (1.0, 1.0):  # the defaults leave the compiled batch as it is
            self.sim.set_dynamics_params(mass_scale=cfg.mass_scale, gain_scale=cfg.gain_scale)
        self.xp = xp = NUMPY if arrays == "numpy" else torch_namespace(str(self.sim.device))
        if not xp.is_numpy and self.sim.has_device_state:
            self.sim.use_device_state()  # Warp: state, references and targets stay where they are
        self.actions = self.system.action_space(self.robot, cfg, n, xp, self.nominal_skates)
        self.num_actions = self.actions.num_actions
        self.episode_length = xp.zeros(n, dtype=xp.int64)
        self.episode_return = xp.zeros(n, dtype=xp.float64)
        self.divergence_count = 0
        self.env_steps = 0  # control steps taken, summed over envs (the amplitude curriculum's clock)
        self.state: BatchState = self._sim_state()
        self.reset_envs(np.arange(n))

    # -- construction ------------------------------------------------------
    def _chain_kinematics(self):
        try:
            return SkateKinematics(self.robot)
        except ValueError:  # not all-hinge chains (the simple system): generic FK
            return None

    def _sim_state(self, s: BatchState | None = None) -> BatchState:
        """The backend's state (``s``, or its current one) in the core's namespace: as it
        is on numpy and from a backend that hands out device tensors (Warp), else copied
        onto the device (the backend may reuse the arrays it returned)."""
        xp = self.xp
        if s is None:
            s = self.sim.device_state() if self.sim.state_on_device else self.sim.state()
        if xp.is_numpy or self.sim.state_on_device:
            return s
        return BatchState(**{f: xp.asarray(np.array(getattr(s, f))) for f in BatchState.__dataclass_fields__})

    # -- reset ---------------------------------------------------------------
    def reset_envs(self, ids: np.ndarray) -> None:
        """Start new episodes in ``ids`` with freshly drawn randomisation."""
        ids = np.asarray(ids, dtype=int)
        if ids.size == 0:
            return
        k = len(ids)
        if self.env_rngs is None:
            friction, shift, scale, q_noise, qd_noise = self._draw_episodes(self.rng, k)
            dynamics = self._draw_dynamics(self.rng, k)
        else:  # each env from its own stream, exactly as a lone env with that stream draws
            draws = [self._draw_episodes(self.env_rngs[i], 1) + (self._draw_dynamics(self.env_rngs[i], 1),)
                     for i in ids]
            friction, shift, scale, q_noise, qd_noise = (np.concatenate(d) for d in list(zip(*draws))[:5])
            dynamics = None if draws[0][5] is None else tuple(np.concatenate(d) for d in zip(*(x[5] for x in draws)))
        self.sim.set_terrain_params(ids, friction=friction, shift=shift, amplitude_scale=scale)
        if dynamics is not None:
            self.sim.set_dynamics_params(ids, mass_scale=dynamics[0], gain_scale=dynamics[1])
        pos = np.zeros((k, 3))
        pos[:, 2] = self._spawn_height(shift, scale)
        nj = len(self.robot.joint_names)
        q = np.tile(self.robot.default_joint_vector(), (k, 1))
        qd = np.zeros((k, nj))
        act = self.sim.actuated_index
        q[:, act] += q_noise
        qd[:, act] += qd_noise
        self.sim.reset(ids, base_pos=pos, joint_pos=q, joint_vel=qd)
        xp = self.xp
        tids = xp.asarray(ids)  # the same ids on the core's device
        self.actions.reset(tids)
        # the servo targets restart at the action space's start references
        self.sim.set_references(ids, self.actions.targets()[tids])
        self.episode_length[tids] = 0
        self.episode_return[tids] = 0.0
        fresh = self._sim_state()
        for f in BatchState.__dataclass_fields__:
            getattr(self.state, f)[tids] = getattr(fresh, f)[tids]
        self.task.reset(ids, self.state.base_pos[tids])

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Reset every environment (reseeding the randomisation if ``seed`` is given); returns obs."""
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
        xp = self.xp
        q, qd = state.joint_pos, state.joint_vel
        if self._chain is not None:
            kin = self._chain
            act = xp.const(self.sim.actuated_index)
            R, p, J = kin.jacobian(kin.limb_q(q[:, act]))
            twist = (J @ kin.limb_q(qd[:, act])[..., None])[..., 0]  # (N, 4, 6): v, omega
            c, s_ = R[..., 0, 0], R[..., 1, 0]
            w = twist[..., 3:]
            dphi = w[..., 2] - R[..., 2, 0] * (w[..., 0] * c + w[..., 1] * s_) / (c * c + s_ * s_)
            states = xp.concatenate([p, xp.arctan2(s_, c)[..., None]], axis=-1)
            return states, xp.concatenate([twist[..., :3], dphi[..., None]], axis=-1)
        h = 1e-5
        both = self.fk.skate_states(xp.stack([q - h * qd, q + h * qd]))
        return 0.5 * (both[0] + both[1]), (both[1] - both[0]) / (2 * h)

    def observe(self) -> np.ndarray:
        """(N, num_obs) float32: base state, skate (or joint) states and rates, task terms."""
        s, xp = self.state, self.xp
        own, skates = self.system.observe(self, s)
        parts = [s.base_pos, s.base_quat, s.base_lin_vel, s.base_ang_vel, *own]
        parts.append(self.task.observe(s.base_pos, s.base_quat))
        if self.cfg.height_scan_radius > 0:  # sampled from the height field on the host
            sk = self.skate_states(s)[0] if skates is None else skates
            parts.append(xp.asarray(self.height_scan(np.asarray(xp.host(sk)))))
        return xp.astype(xp.concatenate(parts, axis=1), xp.float32)

    # -- step ----------------------------------------------------------------
    def _diverged(self, s: BatchState) -> np.ndarray:
        """Environments whose simulation blew up in the last step: a state that is
        not finite or too fast, or one the engine itself found unstable and reset
        (MuJoCo resets a NaN/Inf/huge state to its initial pose and warns; the
        reset state looks healthy, so the engine's own report is what counts).
        The terms are kept for :meth:`_divergence_reasons`."""
        xp = self.xp
        engine = xp.asarray(self.sim.engine_resets())
        finite = xp.ones_like(engine)
        for a in (s.base_pos, s.base_quat, s.base_lin_vel, s.base_ang_vel, s.joint_pos, s.joint_vel):
            finite &= xp.isfinite(a).all(axis=1)
        act = xp.const(self.sim.actuated_index)
        with np.errstate(invalid="ignore"):
            base_speed = xp.norm(xp.nan_to_num(s.base_lin_vel, nan=np.inf), axis=1)
            joint_speed = xp.amax(xp.abs(xp.nan_to_num(s.joint_vel[:, act], nan=np.inf)), axis=1)
        self._divergence_terms = (engine, finite, base_speed, joint_speed)
        return engine | ~finite | (base_speed > self.cfg.max_base_speed) | (joint_speed > self.cfg.max_joint_speed)

    def _divergence_reasons(self, ids, base_z) -> list[str]:
        """Why each of envs ``ids`` counted as diverged in the last step, for the warning. A
        robot that leaves the height field falls freely until its speed passes
        ``max_base_speed``: its finite state and low base height tell that from a blow-up."""
        engine, finite, base_speed, joint_speed = (self.xp.host(t) for t in self._divergence_terms)
        z = self.xp.host(base_z)
        out = []
        for i in ids:
            why = (["the engine reset it"] if engine[i] else []) + (["a state not finite"] if not finite[i] else [])
            if finite[i] and base_speed[i] > self.cfg.max_base_speed:  # the height says whether it fell off
                why.append(f"base speed {base_speed[i]:.1f} m/s over max_base_speed {self.cfg.max_base_speed:g} "
                           f"at base z {z[i]:.1f} m")
            if finite[i] and joint_speed[i] > self.cfg.max_joint_speed:
                why.append(f"joint speed {joint_speed[i]:.1f} rad/s over max_joint_speed {self.cfg.max_joint_speed:g}")
            out.append(f"env {i}: {', '.join(why)}")
        return out

    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, StepInfo]:
        """Returns (obs, reward, terminated, truncated, info); finished envs are reset
        and ``obs`` is already the first observation of their next episode."""
        if self.xp.is_numpy and np.iscomplexobj(actions):  # the torch namespace checks its own
            raise ActionError(f"actions must be real numbers in {{-1, 0, 1}}, got dtype {np.asarray(actions).dtype}")
        return self.step_targets(self.actions.apply(actions))

    def step_targets(self, targets) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, StepInfo]:
        """One control step with servo targets given directly (the open-loop gait
        bypasses the action lattice this way); otherwise as :meth:`step`."""
        xp = self.xp
        prev_pos = xp.copy(self.state.base_pos)
        # the backend takes the targets where they are: on Warp's device they stay there
        # (use_device_state), a host engine copies them to the host
        s = self._sim_state(self.sim.step(targets))
        self.state = s
        diverged = self._diverged(s)
        reward = xp.where(diverged, 0.0, self.task.reward(prev_pos, s.base_pos))
        success = self.task.success(s.base_pos) & ~diverged
        fell = fallen(s.torso_contact, s.base_quat)
        extra = self.system.terminated(s)
        if extra is not None:
            fell |= extra
        terminated = fell | success | diverged
        self.episode_length += 1
        self.env_steps += self.num_envs
        self.episode_return += reward
        truncated = (self.episode_length >= self.max_episode_length) & ~terminated
        done = terminated | truncated
        info: StepInfo = {"success": success, "fell": fell & ~diverged, "diverged": diverged, "time_out": truncated}
        if done.any():
            ids = xp.flatnonzero(done)
            info["episodes"] = {
                "ids": ids, "return": xp.copy(self.episode_return[ids]), "length": xp.copy(self.episode_length[ids]),
                "success": xp.copy(success[ids]), "end_pos": xp.copy(s.base_pos[ids]),
                "fell": xp.copy(fell[ids]), "diverged": xp.copy(diverged[ids])}
            if diverged.any():
                self.divergence_count += int(diverged.sum())
                bad = xp.host(xp.flatnonzero(diverged))
                log.warning("diverged simulation reset in env(s) %s (%s; total %d)", bad.tolist(),
                            "; ".join(self._divergence_reasons(bad, s.base_pos[:, 2])), self.divergence_count)
            if self.auto_reset or diverged.any():
                self.reset_envs(xp.host(ids) if self.auto_reset else bad)
        return self.observe(), reward, terminated, truncated, info

    def close(self) -> None:
        """Release the backend."""
        self.sim.close()

    # -- exact resume --------------------------------------------------------
    def get_state(self) -> dict:
        """Everything a later step depends on (numpy arrays and plain values):
        the randomisation stream, episode counters, action references, the
        last observed state and the backend's physics state."""
        acts, host = self.actions, (lambda a: np.array(self.xp.host(a)))  # numpy copies on both namespaces
        return {"rng": self.rng.bit_generator.state, "episode_length": host(self.episode_length),
                "episode_return": host(self.episode_return), "divergence_count": self.divergence_count,
                "actions": host(acts.references if isinstance(acts, JointActions) else acts.index),
                "state": {f: host(getattr(self.state, f)) for f in BatchState.__dataclass_fields__},
                "sim": self.sim.get_physics_state(), "env_steps": self.env_steps,
                **({"dynamics": (self.sim.mass_scale.copy(), self.sim.gain_scale.copy())}
                   if self.cfg.mass_scale_range or self.cfg.gain_scale_range else {})}

    def set_state(self, saved: dict) -> None:
        """Put back what :meth:`get_state` returned (same config and backend)."""
        xp = self.xp
        self.rng.bit_generator.state = saved["rng"]
        self.episode_length[:] = xp.asarray(np.asarray(saved["episode_length"]))
        self.episode_return[:] = xp.asarray(np.asarray(saved["episode_return"]))
        self.divergence_count = int(saved["divergence_count"])
        target = self.actions.references if isinstance(self.actions, JointActions) else self.actions.index
        target[:] = xp.asarray(np.asarray(saved["actions"]))
        self.state = BatchState(**{f: xp.asarray(np.array(v)) for f, v in saved["state"].items()})
        self.sim.set_physics_state(saved["sim"])
        self.env_steps = int(saved.get("env_steps", 0))  # absent in checkpoints of earlier skatesims
        if "dynamics" in saved:
            self.sim.set_dynamics_params(mass_scale=saved["dynamics"][0], gain_scale=saved["dynamics"][1])
