"""The batch API every backend provides (the engines' registry is ``backends/engines.py``).

A backend compiles a :class:`~skatesim.description.Scene` and steps N
independent copies of it. It knows nothing of tasks or rewards: targets in,
state out, as arrays in the description's order: numpy arrays on the host, or, on
an engine with ``has_device_state`` (MuJoCo Warp) after :meth:`Backend.use_device_state`,
torch tensors on its device (state, servo references and the targets it accepts).

Adding an engine: a :class:`Backend` subclass in its own module, its options dataclass in
``backends/options.py`` and one entry in ``backends/engines.py``'s ``ENGINES``.
"""
from __future__ import annotations

import time
from abc import ABC, abstractmethod

import numpy as np

from skatesim.arrays import NUMPY, array_namespace, torch_namespace
from skatesim.backends.servo import BatchState, ServoPlan
from skatesim.description import Scene

__all__ = ["Backend", "SimulationError", "check_workers"]


class SimulationError(RuntimeError):
    """A backend could not do what was asked (bad ids, shapes, parameters)."""


class Backend(ABC):
    """N environments of one scene: the contract every engine implements.

    A subclass sets ``name`` and implements the abstract methods: ``_reset``,
    ``_step``, ``_apply_terrain_params`` (the base class validates the
    arguments first and keeps servo references and terrain parameters),
    ``state``, and the probes ``ray_heights``, ``site_poses`` and
    ``mass_properties``. Env ids reach a subclass already checked: a batch of
    ids through :meth:`_ids`, one id through :meth:`env_index`. :meth:`step` and
    :meth:`step_references` are the base class's (checks, the servo references kept, timing)
    and call :meth:`_step` with a :class:`ServoPlan`; no engine overrides them. Subclasses:
    MujocoBatch, PybulletBatch, WarpBatch, WorkerBatch.

    Device state: an engine with ``has_device_state`` (Warp) implements :meth:`device_state`;
    after :meth:`use_device_state` its ``step()`` returns that state and it keeps its servo
    references (``references``, :meth:`set_references`) and accepts targets as torch
    tensors on ``device``, so nothing crosses to the host at the backend's boundary.
    """

    name: str = ""
    device = "cpu"  # where the engine's arrays live (Warp: its Warp device)
    has_device_state: bool = False  # whether device_state() exists (Warp only)
    state_on_device: bool = False  # set by use_device_state(): step() returns device_state()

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
        self._end_limit = self.vmax * scene.dt * scene.decimation  # kept: the torch namespace caches it by identity
        self._rx = NUMPY  # the namespace of the servo references and accepted targets
        self.references = np.zeros((self.num_envs, len(acts)))
        # per-environment terrain parameters
        self.friction = np.full(self.num_envs, scene.terrain.friction)
        self.shift = np.zeros((self.num_envs, 2))
        self.amplitude_scale = np.ones(self.num_envs)
        # what benchmarks read instead of wrapping _step: the last control step's plan (its
        # references per physics step: last_references) and the wall time spent in physics
        self._last_plan: ServoPlan | None = None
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

    @property
    def last_references(self) -> np.ndarray | None:
        """The last control step's servo references per physics step (N, decimation,
        n_actuators) on the host (slewed here when the engine slewed on its device); None
        before the first step."""
        return None if self._last_plan is None else self._last_plan.rows_per_step()

    def _refs_array(self, a):
        """``a`` in the references' namespace: host numpy (a tensor is copied to the host),
        or float64 tensors on the device after use_device_state()."""
        rx = self._rx
        if rx.is_numpy:
            return np.asarray(array_namespace(a).host(a), dtype=float)
        return rx.asarray(a, dtype=rx.float64)

    def _check_targets(self, targets):
        t = self._refs_array(targets)
        if tuple(t.shape) != (self.num_envs, self.num_actuators):
            raise SimulationError(
                f"targets must have shape ({self.num_envs}, {self.num_actuators}), got {tuple(t.shape)}")
        if not bool(self._rx.isfinite(t).all()):
            raise SimulationError("targets contain NaN or infinite values")
        return t

    def set_references(self, env_ids, refs) -> None:
        """Servo references (k, n_actuators) of envs ``env_ids`` (a reset's start references:
        the next step slews from them)."""
        ids = self._ids(env_ids)
        r = self._refs_array(refs)
        if tuple(r.shape) != (len(ids), self.num_actuators):
            raise SimulationError(f"references must have shape ({len(ids)}, {self.num_actuators}), "
                                  f"got {tuple(r.shape)}")
        self.references[self._rx.asarray(ids)] = r

    def use_device_state(self, on: bool = True) -> None:
        """Keep the state, the servo references and the targets on the device (torch tensors
        on ``device``: ``step()`` returns :meth:`device_state`), or back on the host. Only an
        engine with ``has_device_state``."""
        if on and not self.has_device_state:
            raise SimulationError(f"backend '{self.name}' keeps its state on the host (no device_state)")
        host = np.array(self._rx.host(self.references), dtype=float)
        self.state_on_device = bool(on)
        self._rx = torch_namespace(str(self.device)) if on else NUMPY
        self.references = self._refs_array(host)

    def device_state(self) -> BatchState:
        """The state of all N environments as torch tensors on ``device`` (engines with
        ``has_device_state``; the others keep theirs on the host)."""
        raise SimulationError(f"backend '{self.name}' keeps its state on the host (no device_state)")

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
        self.references[self._rx.asarray(ids)] = self._refs_array(q[:, self.actuated_index])
        self._reset(ids, pos, quat, q, qd, lv, av)

    def step(self, targets) -> BatchState:
        """Hold servo targets (N, n_actuators) for ``decimation`` physics steps: the
        references slew toward them at the joints' speed limit (:func:`slewed_references`)."""
        t = self._check_targets(targets)
        return self._run(ServoPlan(self.references, t, self.vmax, self.scene.dt, self.scene.decimation,
                                   self._end_limit))

    def step_references(self, refs) -> BatchState:
        """One control step from explicit servo references (N, decimation, n_actuators),
        one row per physics step, without the slew (benchmarks replay recorded ones)."""
        refs = np.asarray(array_namespace(refs).host(refs), dtype=float)
        want = (self.num_envs, self.scene.decimation, self.num_actuators)
        if refs.shape != want:
            raise SimulationError(f"references must have shape {want}, got {refs.shape}")
        return self._run(ServoPlan.from_rows(refs, self.vmax, self.scene.dt))

    def _run(self, plan: ServoPlan) -> BatchState:
        """The bookkeeping of every control step: the end references kept, the plan kept for
        ``last_references``, the engine's :meth:`_step` timed."""
        self.references = self._refs_array(plan.end())
        self._last_plan = plan
        t0 = time.perf_counter()
        out = self._step(plan)
        self.physics_seconds += time.perf_counter() - t0
        return out

    @abstractmethod
    def _reset(self, ids, pos, quat, q, qd, lin_vel, ang_vel) -> None:
        """Put envs ``ids`` (checked) in the given state, one row per id (world frame)."""

    @abstractmethod
    def _step(self, plan: ServoPlan) -> BatchState:
        """Run ``plan.decimation`` physics steps, the PD law on the plan's row k at step k
        (``plan.rows_per_step()``, or slewed on the device from ``plan.start`` and
        ``plan.target``); the new state (:meth:`device_state` when ``state_on_device``)."""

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

    @staticmethod
    def inertia_stand_in(body) -> np.ndarray:
        """Inertia (3x3, body frame) the engine adds to ``body`` in place of what it cannot say
        (PyBullet: the joints' armature); zero where the engine models the description as written."""
        return np.zeros((3, 3))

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
                "references": np.array(self._rx.host(self.references), dtype=float), "friction": self.friction.copy(),
                "shift": self.shift.copy(), "amplitude_scale": self.amplitude_scale.copy()}

    def set_physics_state(self, saved: dict) -> None:
        """Put back what :meth:`get_physics_state` returned."""
        self.set_terrain_params(None, friction=saved["friction"], shift=saved["shift"],
                                amplitude_scale=saved["amplitude_scale"])
        self.reset(None, **{k: saved[k] for k in ("base_pos", "base_quat", "joint_pos", "joint_vel",
                                                   "base_lin_vel", "base_ang_vel")})
        self.references[:] = self._refs_array(saved["references"])


def check_workers(workers) -> int:
    """``workers`` as a positive int, or SimulationError."""
    if not (isinstance(workers, (int, np.integer)) and workers >= 1):
        raise SimulationError(f"workers must be a positive integer, got {workers!r}")
    return int(workers)
