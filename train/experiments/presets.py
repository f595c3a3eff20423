"""The reproduction's presets (smoke, quick, full, gpu): sizes, seeds and the engines each part
runs on, as one frozen ReproduceConfig (the quick preset's sizes are its QuickConfig); and the
skate-to-goal environment parts 3 and 5 train in."""
from __future__ import annotations

import os
from dataclasses import dataclass, replace


from skatesim import validation as v
from skatesim.backends.engines import BACKENDS, engine
from skatesim.envs.config import EnvConfig
from skatesim.train.ppo.config import PPOConfig
from skatesim.train.report.claims import LIVE_TARGET_SPEED


@dataclass(frozen=True)
class QuickConfig:
    """Sizes of the quick reproduction (the defaults fit 10 minutes on 2 cores).

    The live row trains ss with the shipped run's config (``straight_ss_mujoco_paper``), one
    seed of ``live_seeds`` per core, each until its deterministic policy skates at least
    ``live_target_speed`` on flat ground or ``live_cap_steps`` env steps have run, checking
    every ``live_check_iterations`` PPO iterations; the criterion is in the report before
    the numbers. ``live_num_envs`` / ``live_steps_per_update`` (None: the shipped run's) and
    ``live_episode_length`` only make tests small."""

    live_seeds: tuple[int, ...] = (0, 1)
    live_target_speed: float = LIVE_TARGET_SPEED  # m/s, deterministic, flat ground (the claim's threshold)
    # twice the full run's ss budget (978 iterations of 2,048 steps): about 8 minutes of training
    # on a quiet core (the full run trained ss at 4,278 env steps/s, one run per core of 2); seed 1
    # of the shipped config was still under 0.5 m/s at the full budget on one machine
    live_cap_steps: int = 2_002_944
    live_check_iterations: int = 20  # a speed check every 40,960 env steps
    live_num_envs: int | None = None
    live_steps_per_update: int | None = None
    live_episode_length: int | None = None
    speed_episodes: int = 2  # deterministic episodes per speed check
    straight_episodes: int = 4  # shipped straight policies, per engine
    goal_terrains: int = 100  # the full run's held-out set (seed 10000), MuJoCo
    goal_terrain_seed: int = 10_000
    # PyBullet steps one terrain at about 100 control steps/s: the goal policy's
    # cross-engine row uses the first 30 held-out terrains, paired with MuJoCo's
    engine_terrains: int = 30
    amplitudes: tuple[float, ...] = (0.0, 0.1, 0.2, 0.25)
    amplitude_episodes: int = 3
    timing_iterations: int = 4  # per system, for the throughput rows (the first is not timed)

    def __post_init__(self):
        where = "QuickConfig"
        object.__setattr__(self, "live_seeds", v.distinct_items(
            where, "live_seeds", self.live_seeds, lambda x: v.integer(where, "live_seeds", x, minimum=0)))
        object.__setattr__(self, "live_target_speed", v.number(where, "live_target_speed", self.live_target_speed,
                                                               minimum=0.0, open_min=True))
        for name in ("live_cap_steps", "live_check_iterations", "speed_episodes", "straight_episodes",
                     "goal_terrains", "engine_terrains", "amplitude_episodes", "timing_iterations"):
            object.__setattr__(self, name, v.integer(where, name, getattr(self, name), minimum=1))
        object.__setattr__(self, "goal_terrain_seed", v.integer(where, "goal_terrain_seed", self.goal_terrain_seed,
                                                                minimum=0))
        for name in ("live_num_envs", "live_steps_per_update", "live_episode_length"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, v.integer(where, name, getattr(self, name), minimum=1))
        object.__setattr__(self, "amplitudes", v.distinct_items(
            where, "amplitudes", self.amplitudes, lambda x: v.number(where, "amplitudes", x, minimum=0.0)))


def _or(value, default):
    """An optional field's value, ``default`` where it is None (a checked field is never 0)."""
    return default if value is None else value


@dataclass(frozen=True)
class ReproduceConfig:
    """Sizes of every part; the presets are ``smoke``, ``quick``, ``full`` and ``gpu``.

    ``train_backend`` is the engine of parts 1-4 (MuJoCo; Warp on ``device`` for ``gpu``).
    Runs on the Warp backend use ``warp_num_envs`` environments and the PPO batch
    settings ``warp_steps_per_update`` / ``warp_num_mini_batches`` (None: the CPU runs'
    ``num_envs`` and the paper's ``PPOConfig``); every other PPO and env setting is the
    same on every engine."""

    name: str = "full"
    seeds: tuple[int, ...] = (0, 1, 2)
    straight_steps: int = 1_000_000
    ik_mode_steps: int = 1_000_000  # fs-cs function / cache runs (one seed)
    transfer_steps: int = 200_000
    goal_steps: int = 2_000_000
    # part 3 trains the paper's recipe once per seed: one seed's count is not the recipe's
    # result (issue 18); the first seed's run is the one parts 4-5 reuse and the report details
    goal_seeds: tuple[int, ...] = (0, 1, 2)
    goal_terrains: int = 100
    goal_terrain_seed: int = 10_000  # held out: training uses terrain_seed 0
    engine_straight_steps: int = 1_000_000
    engine_goal_steps: int = 2_000_000
    engine_eval_episodes: int = 50
    sweep_frictions: tuple[float, ...] = (0.3, 0.5, 0.75, 1.0, 1.2)
    sweep_amplitudes: tuple[float, ...] = (0.0, 0.05, 0.1, 0.15, 0.2, 0.25)
    sweep_episodes: int = 10
    num_envs: int = 64
    episode_length: int = 1000  # control steps, training and evaluation (the paper's 1000)
    backends: tuple[str, ...] = ("mujoco", "pybullet")
    # processes per PyBullet batch in process (None: one per core); results do not depend on it
    pybullet_workers: int | None = None
    train_backend: str = "mujoco"
    device: str | None = None  # Warp device of the warp runs ("cuda:0"; None: Warp's preferred one)
    warp_num_envs: int | None = None
    warp_steps_per_update: int | None = None
    warp_num_mini_batches: int | None = None
    # PPO transitions per update of the CPU engines' runs (None: the paper's 2048); only
    # "smoke" sets it, to run its one-iteration trainings in a quarter of the time
    steps_per_update: int | None = None
    # CPUs of the local Ray instance that runs every unit (a training run, an evaluation
    # shard), one CPU each (None: every core); 1: no Ray, one unit after another in
    # this process, each using every core for physics
    jobs: int | None = None
    # the quick preset's sizes: it trains ss live and evaluates the shipped policies (the
    # size fields above belong to the other presets' parts 1-5 and are not used by it)
    quick: QuickConfig | None = None

    def __post_init__(self):
        # every field is checked here, so a preset edited by hand or a replace() with a bad
        # value fails at once, naming the field, instead of a 0 silently meaning "the default"
        where = "ReproduceConfig"
        if not isinstance(self.name, str) or not self.name:
            v.fail(where, "name", self.name, "must be a non-empty string")
        for name in ("seeds", "goal_seeds"):
            object.__setattr__(self, name, v.distinct_items(where, name, getattr(self, name),
                                                            lambda x, n=name: v.integer(where, n, x, minimum=0)))
        for name in ("straight_steps", "ik_mode_steps", "transfer_steps", "goal_steps", "goal_terrains",
                     "engine_straight_steps", "engine_goal_steps", "engine_eval_episodes", "sweep_episodes",
                     "num_envs", "episode_length"):
            object.__setattr__(self, name, v.integer(where, name, getattr(self, name), minimum=1))
        object.__setattr__(self, "goal_terrain_seed", v.integer(where, "goal_terrain_seed", self.goal_terrain_seed,
                                                                minimum=0))
        for name, open_min in (("sweep_frictions", True), ("sweep_amplitudes", False)):  # mu > 0, amplitude >= 0
            def in_range(x, n=name, o=open_min):
                return v.number(where, n, x, minimum=0.0, open_min=o)
            object.__setattr__(self, name, v.distinct_items(where, name, getattr(self, name), in_range))
        object.__setattr__(self, "backends", v.distinct_items(where, "backends", self.backends,
                                                              lambda b: v.choice(where, "backends", b, BACKENDS)))
        v.choice(where, "train_backend", self.train_backend, BACKENDS)
        if self.device is not None and (not isinstance(self.device, str) or not self.device):
            v.fail(where, "device", self.device, "must be None or a Warp device name such as 'cuda:0' or 'cpu'")
        for name in ("pybullet_workers", "warp_num_envs", "warp_steps_per_update", "warp_num_mini_batches",
                     "steps_per_update", "jobs"):  # None means "the default"; 0 is an error, not a default
            if getattr(self, name) is not None:
                object.__setattr__(self, name, v.integer(where, name, getattr(self, name), minimum=1))
        if isinstance(self.quick, dict):  # read back from reproduce_config.json
            object.__setattr__(self, "quick", QuickConfig(**self.quick))
        if self.quick is not None and not isinstance(self.quick, QuickConfig):
            v.fail(where, "quick", self.quick, "must be None or a QuickConfig")

    @property
    def processes(self) -> int:
        """Units run at once on this machine."""
        return int(self.jobs or os.cpu_count() or 1)

    @property
    def workers(self) -> int:
        """Worker processes for PyBullet batches (default: one per core)."""
        return int(self.pybullet_workers or os.cpu_count() or 1)

    def env_kw(self, backend: str) -> dict:
        """EnvConfig fields that depend on the engine a run trains on: backend, the number
        of environments, the Warp device."""
        if "device" not in engine(backend).option_names:  # a CPU engine: the preset's CPU sizes
            return {"backend": backend, "num_envs": self.num_envs}
        return {"backend": backend, "num_envs": _or(self.warp_num_envs, self.num_envs), "device": self.device}

    def ppo(self, backend: str) -> PPOConfig:
        """The PPO settings of a run on ``backend``: the paper's, but for the batch sizes of
        a Warp run where the preset sets them (see :meth:`preset`, "gpu") and the CPU
        engines' ``steps_per_update`` where it is set ("smoke")."""
        base = PPOConfig()
        if "device" not in engine(backend).option_names:
            return replace(base, steps_per_update=_or(self.steps_per_update, base.steps_per_update))
        return replace(base, steps_per_update=_or(self.warp_steps_per_update, base.steps_per_update),
                       num_mini_batches=_or(self.warp_num_mini_batches, base.num_mini_batches))

    @classmethod
    def preset(cls, name: str) -> "ReproduceConfig":
        """The named sizes: "full" (the paper's), "quick" (its sizes are :class:`QuickConfig`),
        "smoke" or "gpu".

        "gpu" is "full" (the paper's steps, seeds, network, discrete actions, eps and
        1000-step episodes) with parts 1-4 trained on the Warp backend on ``cuda:0`` with
        4096 environments per run, and part 5 over (warp, mujoco, pybullet): a 3 x 3
        matrix, the CPU engines' runs at the paper's 64 environments. Two PPO batch
        settings change with the number of environments, because rsl_rl's rollout is
        (steps per env) x (envs): the paper's 2048 transitions per update would be
        half a step per env at 4096 envs (rounded up to 1: every return bootstrapped
        from the critic after one step). So each env takes 8 steps per update
        (``warp_steps_per_update`` = 32,768 transitions), and the mini-batches grow by
        the same factor, 4 -> 64 (``warp_num_mini_batches``), which keeps the paper's
        mini-batch of 512 transitions and its number of gradient steps per env step
        (4 epochs x 64 mini-batches per 32,768 steps = 4 x 4 per 2,048), so the
        learning rate and clip range keep their meaning. 1 M steps are then 30 updates
        instead of 488, each 16x larger."""
        if name == "full":
            return cls()
        if name == "quick":  # live ss and the shipped policies evaluated now (experiments/quick.py)
            return cls(name="quick", quick=QuickConfig())
        if name == "smoke":
            return cls(name="smoke", seeds=(0,), goal_seeds=(0, 1), straight_steps=1024, ik_mode_steps=512, transfer_steps=512,
                       goal_steps=1024, goal_terrains=2, engine_straight_steps=512, engine_goal_steps=512,
                       engine_eval_episodes=1, sweep_frictions=(0.5, 1.0), sweep_amplitudes=(0.0, 0.2),
                       sweep_episodes=1, num_envs=8, episode_length=50,
                       steps_per_update=512)  # 64 steps per env: one 50-step episode each per update
        if name == "gpu":
            return cls(name="gpu", train_backend="warp", device="cuda:0", backends=("warp", "mujoco", "pybullet"),
                       warp_num_envs=4096, warp_steps_per_update=32_768, warp_num_mini_batches=64)
        raise ValueError(f"unknown preset '{name}'; choose smoke, quick, full or gpu")


# named seeds: each evaluation draws its own stream, whatever ran before it
TRANSFER_EVAL_SEED = 77  # part 2: the ss policy evaluated on ss and on fs-cs
SKATES_TRACE_SEED = 5  # part 4: the sampled fs-cs policy whose skates are traced
MATRIX_EVAL_SEED = 11  # part 5: the train-engine x eval-engine matrix
SWEEP_EVAL_SEED = 21  # part 5: the friction / amplitude mismatch sweep
HELDOUT_EVAL_SEED = 0  # parts 3 and 5: the held-out terrains (per-terrain seeds follow from it)


def goal_env_config(rc: ReproduceConfig, backend: str) -> EnvConfig:
    """Part 3's (and part 5's) skate-to-goal training environment: the paper's terrain."""
    return EnvConfig.for_task("skate-to-goal", system="fs-cs", ik_mode="table", episode_length=rc.episode_length,
                              **rc.env_kw(backend))
