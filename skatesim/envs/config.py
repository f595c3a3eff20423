"""Every setting of a skating environment, as one typed dataclass.

Defaults are the paper's skate-straight set-up; ``EnvConfig.for_task`` gives
the paper's settings for each task. A run dumps this next to its checkpoints.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields, replace

from skatesim import validation as v
from skatesim.backends.engines import BACKENDS, BackendName, Engine, engine
from skatesim.backends.options import EngineOptions, WarpLimits
from skatesim.systems import (DEFAULT_GOAL, IK_MODES, REFERENCE_SLEWS, SYSTEMS, IKMode, ReferenceSlew, System,
                              SystemName, get_system)
from skatesim.tasks import TASKS, Task, TaskName, task_type

# Integer fields (a section's as ``section.field``) and their upper limits: past these a run
# would not fit in memory (decimation and num_envs size the per-step arrays) or make no sense.
INTEGER_LIMITS = {"num_envs": 2**16, "episode_length": 10**7, "decimation": 1000, "num_workers": 256,
                  "seed": 2**63 - 1, "terrain_seed": 2**32 - 1, "warp.nconmax": 2**24, "warp.njmax": 2**20}
# Sections: fields holding one engine's settings as their own small dataclass, a mapping in
# config.yaml (``warp: {nconmax: 64, njmax: 256}``), set one field at a time as ``warp.nconmax``.
SECTIONS: dict[str, type] = {"warp": WarpLimits}
# Fields added after runs were written and policies shipped, with the value that reproduces
# them: a config.yaml or shipped manifest without the key means that value (read_config fills
# it in; a shipped policy is no different for lacking it, skatesim.pretrained.differences).
ADDED_LATER: dict[str, object] = {"reference_slew": "joint"}
# Keys that moved after runs were written and policies shipped: old key -> ``section.field``.
# from_dict, replace, for_task and read_config take the old keys; shipped policies' env configs
# are hashed in the old layout (old_layout, skatesim.pretrained.canonical_env_config).
RENAMED: dict[str, str] = {"warp_nconmax": "warp.nconmax", "warp_njmax": "warp.njmax"}


def _section(name: str, value):
    """Section ``name`` as its dataclass, from one or from a mapping of its fields."""
    cls = SECTIONS[name]
    if isinstance(value, cls):
        return value
    known = [f.name for f in fields(cls)]
    if not isinstance(value, Mapping):
        v.fail("EnvConfig", name, value, f"must be a mapping of {', '.join(known)}")
    for k in value:
        if k not in known:
            v.fail("EnvConfig", f"{name}.{k}", value[k], f"is not a setting of section '{name}' ({', '.join(known)})")
    return cls(**value)


def sectioned(settings: Mapping, base: "EnvConfig | None" = None) -> dict:
    """``settings`` as EnvConfig's keyword arguments: an old key (:data:`RENAMED`) as where it is
    now, and ``section.field`` keys gathered into their section, over ``base``'s (or the defaults)."""
    out, parts = {}, {}
    for key, value in settings.items():
        section, dot, name = RENAMED.get(key, key).partition(".")
        if dot:
            parts.setdefault(section, {})[name] = value
        else:
            out[key] = value
    for section, given in parts.items():
        if section not in SECTIONS:
            v.fail("EnvConfig", f"{section}.{next(iter(given))}", next(iter(given.values())),
                   f"names no section of the config (sections: {', '.join(SECTIONS)})")
        start = out.get(section, getattr(base, section) if base is not None else {})
        out[section] = {**asdict(_section(section, start)), **given}
    return out


def old_layout(d: Mapping) -> dict:
    """An env config dict (:meth:`EnvConfig.to_dict`) with its sections spread back into the keys
    they had before (:data:`RENAMED` inverted), where the section stands: the layout the shipped
    policies' env configs were hashed in. A dict already in that layout comes back as it was."""
    back = {new: old for old, new in RENAMED.items()}
    out = {}
    for key, value in d.items():
        if key not in SECTIONS or not isinstance(value, Mapping):
            out[key] = value
            continue
        rest = {k: x for k, x in value.items() if f"{key}.{k}" not in back}
        out.update({back[f"{key}.{k}"]: x for k, x in value.items() if f"{key}.{k}" in back})
        if rest:  # a section field that never had a flat name stays in its section
            out[key] = rest
    return out


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines a batch of skating environments; defaults follow the paper."""
    task: TaskName = "skate-straight"
    system: SystemName = "ss"
    backend: BackendName = "mujoco"
    num_envs: int = 64
    ik_mode: IKMode = "table"  # systems that need IK (fs-cs) only
    # systems that need IK (fs-cs) only, refused on the others: 'joint' slews each joint target
    # on its own (the backends', the paper's set-up), 'task' slews the skate references before
    # the IK so the step keeps its direction (skatesim/ik/slew.py)
    reference_slew: ReferenceSlew = "joint"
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
    # training randomisation (recipes 'randomised', 'robust'): per episode, each env's mass and
    # gain scale drawn uniformly from these (times mass_scale / gain_scale); None: not drawn.
    # Evaluation (train/evaluation/evaluate.py) runs the nominal dynamics.
    mass_scale_range: tuple[float, float] | None = None
    gain_scale_range: tuple[float, float] | None = None
    # terrain curriculum (recipe 'curriculum'): with terrain_amplitude_range (lo, hi), episodes
    # draw their amplitude from [lo, lo + (hi - lo) * min(1, t / amplitude_curriculum_steps)],
    # t the env steps this batch has taken; 0: no curriculum, the whole range from the start
    amplitude_curriculum_steps: int = 0
    # perceptive observation (recipe 'perceptive'; the paper's policy is blind): > 0 appends,
    # per skate, the terrain height (m, world z) under the skate and +-radius from it in world x
    # and y (5 points) from the height field; 0: blind
    height_scan_radius: float = 0.0
    goal: tuple[float, float] = DEFAULT_GOAL
    success_radius: float = 0.2
    # reward added on the step that reaches the goal (recipe 'staged-bonus'); 0: the paper's
    # progress-only reward. Evaluation (train/evaluation/evaluate.py) reports progress-only returns.
    success_bonus: float = 0.0
    # divergence guard: a state beyond these is treated as a diverged simulation
    max_base_speed: float = 50.0  # m/s
    max_joint_speed: float = 500.0  # rad/s or m/s
    seed: int = 0
    num_threads: int | None = None  # MuJoCo rollout threads (None: one per core)
    # processes stepping the backend; > 1 splits the envs over worker processes
    # (PyBullet steps on one core otherwise). Same results as 1, bit for bit.
    num_workers: int = 1
    # Warp device for backend 'warp' ("cuda:0", "cpu"; None: Warp's preferred device); the
    # other backends ignore it, so a policy trained on warp evaluates on them unchanged
    device: str | None = None
    # MJWarp's limits (nconmax, njmax: backends/options.py WarpLimits); a mapping of them is
    # taken too. Engine options reach the backend only as engine_options().
    warp: WarpLimits = WarpLimits()

    def __post_init__(self):
        where = "EnvConfig"

        def keep(name, value):  # frozen: store the checked, plain-typed value ('warp.njmax': a section's)
            section, _, field = name.rpartition(".")
            if section:
                name, value = section, replace(getattr(self, section), **{field: value})
            object.__setattr__(self, name, value)

        def setting(name):
            section, _, field = name.rpartition(".")
            return getattr(getattr(self, section), field) if section else getattr(self, name)

        for name in SECTIONS:
            keep(name, _section(name, getattr(self, name)))

        v.choice(where, "task", self.task, tuple(TASKS))
        v.choice(where, "system", self.system, SYSTEMS)
        v.choice(where, "backend", self.backend, BACKENDS)
        v.choice(where, "ik_mode", self.ik_mode, IK_MODES)
        v.choice(where, "reference_slew", self.reference_slew, REFERENCE_SLEWS)
        if self.reference_slew != "joint" and not self.system_spec.needs_ik:
            ik_systems = [n for n in SYSTEMS if get_system(n).needs_ik]
            v.fail(where, "reference_slew", self.reference_slew, f"needs a system with IK ({', '.join(ik_systems)}; "
                   f"system '{self.system}' has none)")
        for f, hi in INTEGER_LIMITS.items():
            keep(f, v.integer(where, f, setting(f), minimum=0 if f in ("seed", "terrain_seed") else 1, maximum=hi))
        if self.device is not None and not (isinstance(self.device, str) and self.device):
            v.fail(where, "device", self.device, "must be a Warp device name such as 'cuda:0' or 'cpu'")
        if self.num_workers != 1 and not self.engine.worker_processes:
            v.fail(where, "num_workers", self.num_workers,
                   f"must be 1 for backend '{self.backend}' (its worlds run on one device)")
        if self.num_threads is not None:
            keep("num_threads", v.integer(where, "num_threads", self.num_threads, minimum=1, maximum=4096))
        keep("dt", v.number(where, "dt", self.dt, minimum=0, maximum=0.05, open_min=True))
        for f in ("eps_y", "eps_phi", "eps_joint", "box_y", "box_phi", "terrain_period",
                  "success_radius", "max_base_speed", "max_joint_speed", "mass_scale", "gain_scale"):
            keep(f, v.number(where, f, getattr(self, f), minimum=0, open_min=True))
        for f in ("terrain_amplitude", "init_joint_noise", "init_velocity_noise", "success_bonus"):
            keep(f, v.number(where, f, getattr(self, f), minimum=0))
        keep("friction_range", v.interval(where, "friction_range", self.friction_range, minimum=0, open_min=True))
        keep("shift_range", v.interval(where, "shift_range", self.shift_range))
        if self.terrain_amplitude_range is not None:
            keep("terrain_amplitude_range",
                 v.interval(where, "terrain_amplitude_range", self.terrain_amplitude_range, minimum=0))
        for f in ("mass_scale_range", "gain_scale_range"):
            if getattr(self, f) is not None:
                keep(f, v.interval(where, f, getattr(self, f), minimum=0, open_min=True))
        keep("amplitude_curriculum_steps", v.integer(where, "amplitude_curriculum_steps",
                                                     self.amplitude_curriculum_steps, minimum=0, maximum=10**12))
        if self.amplitude_curriculum_steps and self.terrain_amplitude_range is None:
            v.fail(where, "amplitude_curriculum_steps", self.amplitude_curriculum_steps,
                   "needs terrain_amplitude_range (the range the curriculum opens)")
        keep("height_scan_radius", v.number(where, "height_scan_radius", self.height_scan_radius, minimum=0,
                                            maximum=1.0))
        keep("goal", v.vector(where, "goal", self.goal, 2))
        if self.success_bonus and not self.task_type.has_success:
            goal_tasks = [n for n, t in TASKS.items() if t.has_success]
            v.fail(where, "success_bonus", self.success_bonus, f"needs a task with a success ({', '.join(goal_tasks)}; "
                   f"task '{self.task}' has none)")
        for f, eps in (("box_y", "eps_y"), ("box_phi", "eps_phi")):
            r = getattr(self, f) / getattr(self, eps)
            if abs(r - round(r)) > 1e-6:
                v.fail(where, f, getattr(self, f),
                       f"must be a whole multiple of {eps} = {getattr(self, eps)} (the action lattice)")

    @classmethod
    def for_task(cls, task: str, **overrides) -> "EnvConfig":
        """The paper's settings: skate-to-goal trains on sinusoid terrain of
        amplitude 0.1 m, mu in [0.5, 1], shifted by [-1, 1] m per episode."""
        base = {"task": task, **task_type(task).paper_env}
        base.update(overrides)
        return cls(**sectioned(base))

    @property
    def system_spec(self) -> System:
        """The system this config runs (its robot, action space, observation, termination)."""
        return get_system(self.system)

    @property
    def task_type(self) -> type[Task]:
        """The task class this config runs."""
        return task_type(self.task)

    @property
    def engine(self) -> Engine:
        """The backend's registry entry (its options type, default array namespace)."""
        return engine(self.backend)

    def engine_options(self) -> EngineOptions:
        """The backend's own options dataclass, from this config's engine settings (each engine
        takes the ones it has: threads for MuJoCo, workers for the CPU engines, Warp's device and limits)."""
        return self.engine.options.from_settings(num_threads=self.num_threads, workers=self.num_workers,
                                                 device=self.device, **asdict(self.warp))

    @property
    def control_dt(self) -> float:
        """Control period (s): physics step times decimation."""
        return self.dt * self.decimation

    def replace(self, **changes) -> "EnvConfig":
        """A copy with the given fields changed; a section's field by ``section.field`` (or the
        key it had before, :data:`RENAMED`) changes it alone: ``replace(**{"warp.njmax": 512})``."""
        return replace(self, **sectioned(changes, self))

    @classmethod
    def from_dict(cls, d: dict) -> "EnvConfig":
        """Rebuild a config from :meth:`to_dict`'s output (JSON lists back to tuples); a field
        added later that ``d`` lacks takes the value it had before (:data:`ADDED_LATER`), and a
        key that moved is read where it is now (:data:`RENAMED`: a config.yaml of older runs)."""
        env = sectioned({**ADDED_LATER, **d})
        for k in ("friction_range", "shift_range", "terrain_amplitude_range", "goal"):
            if env.get(k) is not None:
                env[k] = tuple(env[k])
        return cls(**env)

    def to_dict(self) -> dict:
        """The config as a plain (JSON-ready) dict."""
        return asdict(self)
