"""Every setting of a skating environment, as one typed dataclass.

Defaults are the paper's skate-straight set-up; ``EnvConfig.for_task`` gives
the paper's settings for each task. A run dumps this next to its checkpoints.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

from skatesim.systems import SYSTEMS

IK_MODES = ("function", "table", "cache")


@dataclass(frozen=True)
class EnvConfig:
    task: str = "skate-straight"
    system: str = "ss"
    backend: str = "mujoco"
    num_envs: int = 64
    ik_mode: str = "table"  # fs-cs only
    episode_length: int = 1000  # control steps (paper)
    dt: float = 0.002  # physics step (s)
    decimation: int = 10  # physics steps per control step: 50 Hz control
    # action lattice: the paper's eps = 0.01; y and phi may differ
    eps_y: float = 0.01
    eps_phi: float = 0.01
    eps_joint: float = 0.01
    box_y: float = 0.1  # skate y offsets within +-box_y (m)
    box_phi: float = 0.3  # skate yaw offsets within +-box_phi (rad)
    # randomisation, one range per field, drawn per episode
    friction_range: tuple[float, float] = (1.0, 1.0)
    terrain_amplitude: float = 0.0  # m; 0 is flat ground
    terrain_amplitude_range: tuple[float, float] | None = None  # per episode, for evaluation
    terrain_period: float = 2 * math.pi
    terrain_seed: int = 0
    shift_range: tuple[float, float] = (-1.0, 1.0)  # m, per episode, in x and y (non-flat terrain)
    init_joint_noise: float = 0.01  # rad (or m for slides), uniform, on actuated joints
    init_velocity_noise: float = 0.05  # rad/s (or m/s), uniform
    # dynamics mismatch, per environment on the built batch (evaluation sweeps): every mass
    # and inertia (armature included) times mass_scale, the servos' kp times gain_scale
    mass_scale: float = 1.0
    gain_scale: float = 1.0
    goal: tuple[float, float] = (5.0, 0.0)
    success_radius: float = 0.2
    # divergence guard: a state beyond these is treated as a diverged simulation
    max_base_speed: float = 50.0  # m/s
    max_joint_speed: float = 500.0  # rad/s or m/s
    seed: int = 0
    num_threads: int | None = None  # MuJoCo rollout threads (None: one per core)
    # processes stepping the backend; > 1 splits the envs over worker processes
    # (PyBullet steps on one core otherwise). Same results as 1, bit for bit.
    num_workers: int = 1

    def __post_init__(self):
        from skatesim.tasks import TASKS

        def bad(name, why):
            raise ValueError(f"EnvConfig: '{name}' = {getattr(self, name)!r} {why}")

        if self.task not in TASKS:
            bad("task", f"must be one of {tuple(TASKS)}")
        if self.system not in SYSTEMS:
            bad("system", f"must be one of {SYSTEMS}")
        if self.backend not in ("mujoco", "pybullet"):
            bad("backend", "must be 'mujoco' or 'pybullet'")
        if self.ik_mode not in IK_MODES:
            bad("ik_mode", f"must be one of {IK_MODES}")
        for f in ("num_envs", "episode_length", "decimation", "num_workers"):
            if not (isinstance(getattr(self, f), int) and getattr(self, f) >= 1):
                bad(f, "must be a positive integer")
        for f in ("dt", "eps_y", "eps_phi", "eps_joint", "box_y", "box_phi", "terrain_period",
                  "success_radius", "max_base_speed", "max_joint_speed", "mass_scale", "gain_scale"):
            v = getattr(self, f)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                bad(f, "must be a positive finite number")
        for f in ("terrain_amplitude", "init_joint_noise", "init_velocity_noise"):
            v = getattr(self, f)
            if not (math.isfinite(v) and v >= 0):
                bad(f, "must be >= 0")
        for f in ("friction_range", "shift_range", "terrain_amplitude_range"):
            v = getattr(self, f)
            if v is None:
                continue
            if len(v) != 2 or not v[0] <= v[1]:
                bad(f, "must be a (low, high) pair with low <= high")
        if self.friction_range[0] <= 0:
            bad("friction_range", "must be positive")
        if self.terrain_amplitude_range is not None and self.terrain_amplitude_range[0] < 0:
            bad("terrain_amplitude_range", "must be >= 0")
        for f, eps in (("box_y", "eps_y"), ("box_phi", "eps_phi")):
            r = getattr(self, f) / getattr(self, eps)
            if abs(r - round(r)) > 1e-6:
                bad(f, f"must be a whole multiple of {eps} = {getattr(self, eps)} (the action lattice)")

    @classmethod
    def for_task(cls, task: str, **overrides) -> "EnvConfig":
        """The paper's settings: skate-to-goal trains on sinusoid terrain of
        amplitude 0.1 m, mu in [0.5, 1], shifted by [-1, 1] m per episode."""
        base = {"task": task}
        if task == "skate-to-goal":
            base.update(friction_range=(0.5, 1.0), terrain_amplitude=0.1)
        base.update(overrides)
        return cls(**base)

    @property
    def control_dt(self) -> float:
        return self.dt * self.decimation

    def replace(self, **changes) -> "EnvConfig":
        return replace(self, **changes)

    def to_dict(self) -> dict:
        return asdict(self)
