"""The batch API every backend provides, and the one servo law they share.

A backend compiles a :class:`~skatesim.description.Scene` and steps N
independent copies of it. It knows nothing of tasks or rewards: targets in,
state out, as plain numpy arrays in the description's order.
"""
from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, fields

import numpy as np

from skatesim.description import Scene

BACKENDS = ("mujoco", "pybullet", "warp")


class SimulationError(RuntimeError):
    """A backend could not do what was asked (bad ids, shapes, parameters)."""


@dataclass
class BatchState:
    """State of N environments. Frames: world, z up; quaternions (w, x, y, z);
    both base velocities are expressed in the world frame."""

    base_pos: np.ndarray  # (N, 3)
    base_quat: np.ndarray  # (N, 4)
    base_lin_vel: np.ndarray  # (N, 3)
    base_ang_vel: np.ndarray  # (N, 3)
    joint_pos: np.ndarray  # (N, n_joints), description order
    joint_vel: np.ndarray  # (N, n_joints)
    # Contact flags, true if it happened at any physics step of the last control step
    torso_contact: np.ndarray  # (N,) the root body touched the ground
    nonskate_contact: np.ndarray  # (N,) any body but the skate wheels touched the ground
    self_contact: np.ndarray  # (N,) two bodies of the robot touched

    def copy(self) -> "BatchState":
        """A deep copy (every array copied)."""
        return BatchState(**{f.name: getattr(self, f.name).copy() for f in fields(self)})

    def subset(self, idx) -> "BatchState":
        """The state of the environments ``idx`` (numpy indexing)."""
        return BatchState(**{f.name: getattr(self, f.name)[idx] for f in fields(self)})


def slewed_references(ref: np.ndarray, target: np.ndarray, vmax: np.ndarray,
                      dt: float, decimation: int) -> np.ndarray:
    """Servo references for each physics step of one control step.

    The reference moves toward the target at most ``vmax * dt`` per physics
    step (the joint speed rating). Returns (N, decimation, n_act)."""
    k = np.arange(1, decimation + 1)[None, :, None]
    step = vmax[None, None, :] * dt * k
    delta = (target - ref)[:, None, :]
    return ref[:, None, :] + np.clip(delta, -step, step)


def pd_torque(ref, q, qd, kp, kd, tau_max):
    """The PD servo law (see :class:`~skatesim.description.Actuator`)."""
    return np.clip(kp * (ref - q) - kd * qd, -tau_max, tau_max)


class Backend(ABC):
    """N environments of one scene: the contract every engine implements.

    A subclass sets ``name`` and implements the abstract methods: ``_reset``,
    ``_step``, ``_apply_terrain_params`` (the base class validates the
    arguments first and keeps servo references and terrain parameters),
    ``state``, and the probes ``ray_heights``, ``site_poses`` and
    ``mass_properties``. Env ids reach a subclass already checked: a batch of
    ids through :meth:`_ids`, one id through :meth:`env_index`. Subclasses:
    MujocoBatch, PybulletBatch, WorkerBatch.
    """

    name: str = ""
    device = "cpu"  # where the engine's arrays live (Warp: its Warp device)
    # whether step() can hand out the state as torch tensors on ``device`` (device_state):
    # Warp only; the env core on torch sets ``state_on_device`` where it is True
    has_device_state: bool = False
    state_on_device: bool = False

    def __init__(self, scene: Scene, num_envs: int):
        if not (isinstance(num_envs, (int, np.integer)) and num_envs >= 1):
            raise SimulationError(f"num_envs must be a positive integer, got {num_envs!r}")
        self.scene = scene
        self.num_envs = int(num_envs)
        robot = scene.robot
        self.joint_names = robot.joint_names
        self.actuated_joint_names = robot.actuated_joint_names
        self.actuated_index = np.array([self.joint_names.index(n) for n in self.actuated_joint_names], dtype=int)
        acts = robot.actuators
        self.kp = np.array([a.kp for a in acts])
        self.kd = np.array([a.kd for a in acts])
        self.tau_max = np.array([a.torque_limit for a in acts])
        self.vmax = np.array([a.velocity_limit for a in acts])
        self.references = np.zeros((self.num_envs, len(acts)))
        # per-environment terrain parameters
        self.friction = np.full(self.num_envs, scene.terrain.friction)
        self.shift = np.zeros((self.num_envs, 2))
        self.amplitude_scale = np.ones(self.num_envs)
        # what benchmarks read instead of wrapping _step: the servo references of the last
        # control step (N, decimation, n_actuators) and the wall time spent in physics
        self.last_references: np.ndarray | None = None
        self.physics_seconds = 0.0
        # per-environment dynamics mismatch knobs (see set_dynamics_params)
        self.mass_scale = np.ones(self.num_envs)
        self.gain_scale = np.ones(self.num_envs)

    @property
    def num_actuators(self) -> int:
        """Number of servo-driven joints (columns of the targets)."""
        return len(self.actuated_joint_names)

    def _ids(self, env_ids) -> np.ndarray:
        """Env ids (None: all; a boolean mask; integers) as checked integer indices."""
        ids = np.arange(self.num_envs) if env_ids is None else np.atleast_1d(np.asarray(env_ids))
        if ids.dtype == bool:
            if ids.shape != (self.num_envs,):
                raise SimulationError(f"boolean env mask must have shape ({self.num_envs},), got {ids.shape}")
            ids = np.flatnonzero(ids)
        if ids.size and ids.dtype.kind not in "iu":
            raise SimulationError(f"env ids must be integers, got {np.asarray(env_ids).tolist()!r}")
        if ids.size and (ids.min() < 0 or ids.max() >= self.num_envs):
            raise SimulationError(f"env ids {ids.tolist()} out of range [0, {self.num_envs})")
        return ids.astype(int)

    def env_index(self, env_id) -> int:
        """One env id, checked: an integer in [0, num_envs) (no negative indexing)."""
        ids = self._ids(env_id)
        if ids.size != 1:
            raise SimulationError(f"expected one env id, got {env_id!r}")
        return int(ids[0])

    def _site_names(self, names) -> list[str]:
        """``names`` as a list, each a site of the robot, or SimulationError naming the one that is not."""
        known = {s.name for b in self.scene.robot.bodies for s in b.sites}
        names = [names] if isinstance(names, str) else list(names)
        for n in names:
            if n not in known:
                raise SimulationError(f"robot '{self.scene.robot.name}' has no site '{n}'")
        return names

    def _check_targets(self, targets) -> np.ndarray:
        t = np.asarray(targets, dtype=float)
        if t.shape != (self.num_envs, self.num_actuators):
            raise SimulationError(
                f"targets must have shape ({self.num_envs}, {self.num_actuators}), got {t.shape}")
        if not np.all(np.isfinite(t)):
            raise SimulationError("targets contain NaN or infinite values")
        return t

    def set_terrain_params(self, env_ids=None, friction=None, shift=None, amplitude_scale=None):
        """Per-environment friction mu, terrain shift (dx, dy) and amplitude scale."""
        ids = self._ids(env_ids)
        if friction is not None:
            f = np.broadcast_to(np.asarray(friction, dtype=float), ids.shape)
            if np.any(~np.isfinite(f)) or np.any(f <= 0):
                raise SimulationError(f"friction must be positive, got {np.asarray(friction)}")
            self.friction[ids] = f
        if shift is not None:
            s = np.broadcast_to(np.asarray(shift, dtype=float), ids.shape + (2,))
            if not np.all(np.isfinite(s)):
                raise SimulationError("terrain shift must be finite")
            self.shift[ids] = s
        if amplitude_scale is not None:
            a = np.broadcast_to(np.asarray(amplitude_scale, dtype=float), ids.shape)
            if np.any(~np.isfinite(a)) or np.any(a < 0):
                raise SimulationError(f"amplitude scale must be >= 0, got {np.asarray(amplitude_scale)}")
            self.amplitude_scale[ids] = a
        self._apply_terrain_params(ids)

    def set_dynamics_params(self, env_ids=None, mass_scale=None, gain_scale=None):
        """Per-environment total mass scale (every mass and inertia, armature included) and
        servo gain scale (the PD law's stiffness kp; kd is kept: PyBullet's explicit servo
        at dt = 2 ms goes unstable with twice the damping gain), applied without recompiling."""
        ids = self._ids(env_ids)
        for name, value in (("mass_scale", mass_scale), ("gain_scale", gain_scale)):
            if value is None:
                continue
            v = np.broadcast_to(np.asarray(value, dtype=float), ids.shape)
            if np.any(~np.isfinite(v)) or np.any(v <= 0):
                raise SimulationError(f"{name} must be positive and finite, got {np.asarray(value)}")
            getattr(self, name)[ids] = v
        self._apply_dynamics_params(ids)

    def _apply_dynamics_params(self, ids: np.ndarray) -> None:
        raise SimulationError(f"backend '{self.name}' has no mass or gain scale knobs")

    def default_reset_state(self, n: int):
        """Standing in the default pose at the origin, wheels on flat ground."""
        robot = self.scene.robot
        pos = np.tile([0.0, 0.0, robot.standing_height], (n, 1))
        quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        q = np.tile(robot.default_joint_vector(), (n, 1))
        return pos, quat, q

    def reset(self, env_ids=None, base_pos=None, base_quat=None, joint_pos=None,
              joint_vel=None, base_lin_vel=None, base_ang_vel=None) -> None:
        """Put the given environments in a state (defaults: standing, at rest).
        Servo references are set to the actuated joints' positions."""
        ids = self._ids(env_ids)
        n = len(ids)
        dpos, dquat, dq = self.default_reset_state(n)
        nj = len(self.joint_names)

        def arr(v, default, width):
            a = default if v is None else np.broadcast_to(np.asarray(v, dtype=float), (n, width)).copy()
            if not np.all(np.isfinite(a)):
                raise SimulationError("reset state contains NaN or infinite values")
            return a

        pos = arr(base_pos, dpos, 3)
        quat = arr(base_quat, dquat, 4)
        quat = quat / np.linalg.norm(quat, axis=1, keepdims=True)
        q = arr(joint_pos, dq, nj)
        qd = arr(joint_vel, np.zeros((n, nj)), nj)
        lv = arr(base_lin_vel, np.zeros((n, 3)), 3)
        av = arr(base_ang_vel, np.zeros((n, 3)), 3)
        self.references[ids] = q[:, self.actuated_index]
        self._reset(ids, pos, quat, q, qd, lv, av)

    def step(self, targets) -> BatchState:
        """Hold servo targets (N, n_actuators) for ``decimation`` physics steps."""
        t = self._check_targets(targets)
        return self.step_references(
            slewed_references(self.references, t, self.vmax, self.scene.dt, self.scene.decimation))

    def step_references(self, refs) -> BatchState:
        """One control step from explicit servo references (N, decimation, n_actuators),
        one row per physics step, without the slew (benchmarks replay recorded ones)."""
        refs = np.asarray(refs, dtype=float)
        want = (self.num_envs, self.scene.decimation, self.num_actuators)
        if refs.shape != want:
            raise SimulationError(f"references must have shape {want}, got {refs.shape}")
        self.references = refs[:, -1].copy()
        self.last_references = refs
        t0 = time.perf_counter()
        out = self._step(refs)
        self.physics_seconds += time.perf_counter() - t0
        return out

    @abstractmethod
    def _reset(self, ids, pos, quat, q, qd, lin_vel, ang_vel) -> None:
        """Put envs ``ids`` (checked) in the given state, one row per id (world frame)."""

    @abstractmethod
    def _step(self, refs: np.ndarray) -> BatchState:
        """Run ``refs.shape[1]`` physics steps, the PD law on row k at step k; the new state."""

    @abstractmethod
    def _apply_terrain_params(self, ids: np.ndarray) -> None:
        """Make envs ``ids`` hold ``self.friction``, ``self.shift``, ``self.amplitude_scale``."""

    @abstractmethod
    def state(self) -> BatchState:
        """The current state of all N environments."""

    @abstractmethod
    def ray_heights(self, env_id: int, xy: np.ndarray) -> np.ndarray:
        """Ground height under each (x, y), by a downward ray cast in the engine."""

    @abstractmethod
    def site_poses(self, env_id: int, names) -> list[tuple[np.ndarray, np.ndarray]]:
        """World (rotation matrix, position) of each named site of env ``env_id``."""

    @abstractmethod
    def mass_properties(self) -> dict[str, tuple[float, np.ndarray]]:
        """Per body: (mass, inertia matrix about the COM in the body frame), read back from the engine."""

    def close(self) -> None:
        """Release the engine's resources (clients, thread pools, worker processes)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- engine self-resets and exact resume (#14) ---------------------------
    def engine_resets(self) -> np.ndarray:
        """(N,) bool: environments the engine itself found unstable (NaN, Inf or
        huge values) and reset during the last step. Engines that never reset
        on their own report none; their blow-ups show in the state instead."""
        return np.zeros(self.num_envs, dtype=bool)

    def get_physics_state(self) -> dict:
        """Per-environment state a later step depends on, as numpy arrays. This
        generic version holds the base and joint state, references and terrain
        parameters: restoring it is exact in everything but an engine's internal
        caches (PyBullet's contact warm start)."""
        s = self.state()
        return {"base_pos": s.base_pos, "base_quat": s.base_quat, "base_lin_vel": s.base_lin_vel,
                "base_ang_vel": s.base_ang_vel, "joint_pos": s.joint_pos, "joint_vel": s.joint_vel,
                "references": self.references.copy(), "friction": self.friction.copy(),
                "shift": self.shift.copy(), "amplitude_scale": self.amplitude_scale.copy()}

    def set_physics_state(self, saved: dict) -> None:
        """Put back what :meth:`get_physics_state` returned."""
        self.set_terrain_params(None, friction=saved["friction"], shift=saved["shift"],
                                amplitude_scale=saved["amplitude_scale"])
        self.reset(None, **{k: saved[k] for k in ("base_pos", "base_quat", "joint_pos", "joint_vel",
                                                   "base_lin_vel", "base_ang_vel")})
        self.references[:] = saved["references"]


def check_workers(workers) -> int:
    """``workers`` as a positive int, or SimulationError."""
    if not (isinstance(workers, (int, np.integer)) and workers >= 1):
        raise SimulationError(f"workers must be a positive integer, got {workers!r}")
    return int(workers)


def make_backend(name: str, scene: Scene, num_envs: int, workers: int = 1, **kwargs) -> Backend:
    """Pick an engine by name: 'mujoco', 'pybullet' or 'warp' (MuJoCo Warp; ``device=``). ``workers`` > 1 spreads the
    environments over that many processes (:class:`~skatesim.backends.parallel.WorkerBatch`)."""
    check_workers(workers)
    if min(workers, num_envs) > 1:
        from skatesim.backends.parallel import WorkerBatch
        return WorkerBatch(name, scene, num_envs, workers=workers, **kwargs)
    if name == "mujoco":
        from skatesim.backends.mujoco_batch import MujocoBatch
        return MujocoBatch(scene, num_envs, **kwargs)
    if name == "pybullet":
        from skatesim.backends.pybullet_batch import PybulletBatch
        return PybulletBatch(scene, num_envs, **kwargs)
    if name == "warp":
        from skatesim.backends.warp_batch import WarpBatch
        return WarpBatch(scene, num_envs, **kwargs)
    raise SimulationError(f"unknown backend '{name}'; choose one of {BACKENDS}")
