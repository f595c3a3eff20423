"""`skatesim reproduce`: the paper's comparison end to end, plus the cross-engine check.

Parts (each one resumable: a finished part leaves ``parts/<name>.json`` and is
not recomputed; a killed training run resumes from its last checkpoint):

1. straight   ss, fs-cs (IK table) and fs-js, several seeds, same PPO; plus
              fs-cs with live IK (function) and the on-demand table (cache)
              for the wall-clock comparison (paper Figs. 2-4)
2. transfer   the ss policy loaded into fs-cs and trained further (Fig. 2's pink line)
3. goal       fs-cs skate-to-goal on sinusoid terrain; evaluated with the open-loop
              gait on a held-out terrain set (Fig. 5)
4. skates     skate y and phi of the learned fs-cs policy beside the gait (Fig. 6)
5. engines    a policy trained in each engine of ``backends``, each evaluated in every
              one (E x E: 2 x 2 for MuJoCo and PyBullet, 3 x 3 with Warp), and a
              friction / terrain-amplitude mismatch sweep
6. report     DIR/report.md with every figure and the tables holding the same numbers
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from skatesim import validation as v
from skatesim.envs.config import EnvConfig
from skatesim.train.ppo.config import PPOConfig, TrainConfig
from skatesim.train.runs.rundir import every, hold_run_dir
from skatesim.train.jobs.units import JobRunner, Unit, unit_resources
from skatesim.train.report.results import GOAL_CONTROLLERS, Record, Results
from skatesim.train.runs.checkpoints import latest_checkpoint
from skatesim.train.runs.rundir import atomic_write_bytes
from skatesim.train.jobs.training import train_runs
from skatesim.train.evaluation.sweep import METRICS, Cell, grid, run_cells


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

    def __post_init__(self):
        # every field is checked here, so a preset edited by hand or a replace() with a bad
        # value fails at once, naming the field, instead of a 0 silently meaning "the default"
        from skatesim.backends.base import BACKENDS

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
        if backend != "warp":
            return {"backend": backend, "num_envs": self.num_envs}
        return {"backend": backend, "num_envs": _or(self.warp_num_envs, self.num_envs), "device": self.device}

    def ppo(self, backend: str) -> PPOConfig:
        """The PPO settings of a run on ``backend``: the paper's, but for the batch sizes of
        a Warp run where the preset sets them (see :meth:`preset`, "gpu") and the CPU
        engines' ``steps_per_update`` where it is set ("smoke")."""
        base = PPOConfig()
        if backend != "warp":
            return replace(base, steps_per_update=_or(self.steps_per_update, base.steps_per_update))
        return replace(base, steps_per_update=_or(self.warp_steps_per_update, base.steps_per_update),
                       num_mini_batches=_or(self.warp_num_mini_batches, base.num_mini_batches))

    @classmethod
    def preset(cls, name: str) -> "ReproduceConfig":
        """The named sizes: "full" (the paper's), "quick", "smoke" or "gpu".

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
        if name == "quick":
            # 300-step episodes so that short runs still complete episodes (curves have points)
            return cls(name="quick", seeds=(0, 1), goal_seeds=(0, 1), straight_steps=49_152, ik_mode_steps=24_576,
                       transfer_steps=20_480, goal_steps=102_400, goal_terrains=10, engine_straight_steps=30_720,
                       engine_goal_steps=20_480, engine_eval_episodes=4, sweep_frictions=(0.3, 0.75, 1.2),
                       sweep_amplitudes=(0.0, 0.1, 0.25), sweep_episodes=2, num_envs=32, episode_length=300)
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


def _done(out: Path, part: str) -> dict | None:
    p = out / "parts" / f"{part}.json"
    done = json.loads(p.read_text()) if p.is_file() else None
    if part == "engines" and done is not None and "records" not in done:
        return None  # written before typed records: redo it
    return done


def _finish(out: Path, part: str, result: dict) -> dict:
    (out / "parts").mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(out / "parts" / f"{part}.json", json.dumps(result, indent=1).encode())
    return result


def _say(msg: str) -> None:
    print(f"[reproduce] {msg}", flush=True)


def straight_jobs(out: Path, rc: ReproduceConfig) -> tuple[list, list[str], list]:
    """Part 1's runs: their (system, ik, seed, steps), names and (run dir, TrainConfig)."""
    specs = [(s, "table", seed, rc.straight_steps) for s in ("ss", "fs-cs", "fs-js") for seed in rc.seeds]
    specs += [("fs-cs", mode, rc.seeds[0], rc.ik_mode_steps) for mode in ("function", "cache")]
    names, jobs = [], []
    for system, ik, seed, steps in specs:
        name = f"{system}-{ik}_s{seed}" if system == "fs-cs" else f"{system}_s{seed}"
        env = EnvConfig(system=system, ik_mode=ik, episode_length=rc.episode_length, **rc.env_kw(rc.train_backend))
        names.append(name)
        jobs.append((out / "straight" / name, TrainConfig(env=env, ppo=rc.ppo(rc.train_backend), total_steps=steps,
                                                          seed=seed, save_interval=25)))
    return specs, names, jobs


def part_straight(out: Path, rc: ReproduceConfig, runner: JobRunner) -> dict:
    """Part 1: every skate-straight run, as independent units."""
    specs, names, jobs = straight_jobs(out, rc)
    _say(f"straight: {len(jobs)} runs ({', '.join(names)})")
    runs = {}
    for (system, ik, seed, _), name, (d, _), s in zip(specs, names, jobs, train_runs(jobs, runner)):
        runs[name] = {"system": system, "ik": ik if system == "fs-cs" else None, "seed": seed,
                      "run_dir": str(d), "wall_clock_s": s["wall_clock_s"],
                      "final_mean_return": s["mean_return"], "final_mean_length": s["mean_length"]}
    return {"runs": runs, "jobs": rc.processes}


def part_transfer(out: Path, rc: ReproduceConfig, straight: dict, runner: JobRunner) -> dict:
    """Part 2: the ss policy evaluated on ss and on fs-cs, then trained further on fs-cs."""
    src = latest_checkpoint(Path(straight["runs"][f"ss_s{rc.seeds[0]}"]["run_dir"]))
    _say(f"transfer: {src} -> fs-cs, {rc.transfer_steps:,} steps")
    episodes = 8 if rc.name != "smoke" else 1
    evals = [Cell("transfer", "ss", rc.train_backend, str(src), rc.train_backend, episodes=episodes,
                  seed=TRANSFER_EVAL_SEED, overrides=o) for o in ((), (("system", "fs-cs"), ("ik_mode", "table")))]
    on_ss, on_fs = (r.metrics for r in _cells_or_raise(evals, runner))
    env = EnvConfig(system="fs-cs", ik_mode="table", episode_length=rc.episode_length, **rc.env_kw(rc.train_backend))
    cfg = TrainConfig(env=env, ppo=rc.ppo(rc.train_backend), total_steps=rc.transfer_steps, seed=rc.seeds[0],
                      init_from=str(src), save_interval=25)
    [s] = train_runs([(out / "transfer" / "ss_to_fs-cs", cfg)], runner)
    return {"source": str(src), "ss_policy_on_ss_return": on_ss["mean_return"],
            "ss_policy_on_fscs_return_before_training": on_fs["mean_return"],
            "run_dir": str(out / "transfer" / "ss_to_fs-cs"), "final_mean_return": s["mean_return"]}


def goal_env_config(rc: ReproduceConfig, backend: str) -> EnvConfig:
    """Part 3's (and part 5's) skate-to-goal training environment: the paper's terrain."""
    return EnvConfig.for_task("skate-to-goal", system="fs-cs", ik_mode="table", episode_length=rc.episode_length,
                              **rc.env_kw(backend))


def heldout_terrain_set(directory: Path, rc: ReproduceConfig) -> Path:
    """Part 3's evaluation terrains (amplitude [0, 0.2] m, mu [0.5, 1], seeds unused in
    training), made in ``directory`` unless already there; returns its index.json."""
    return goal_terrain_set(directory, rc.goal_terrains, rc.goal_terrain_seed)


def goal_terrain_set(directory: Path, count: int, seed: int) -> Path:
    """``count`` terrains of the held-out distribution (amplitude [0, 0.2] m, mu [0.5, 1]) drawn
    with terrain seed ``seed``, made in ``directory`` unless already there; returns its index.json."""
    from skatesim.terrain import generate_terrain_set, read_index

    index = Path(directory) / "index.json"
    if not index.is_file() or not read_index(index).get("complete", True):  # none, or a kill cut it short
        generate_terrain_set(index.parent, count, seed, amplitude=(0.0, 0.2), friction=(0.5, 1.0))
    return index


def _cells_or_raise(cells: list[Cell], runner: JobRunner, terrain_sets=None, done_dir=None,
                    root: Path | None = None) -> list[Record]:
    """The cells' records; the reproduction needs every number, so a failed cell stops it.
    With ``root``, a cell's checkpoint is a path relative to it (so its key, and its kept
    finished-cell file, survive the directory being moved or copied)."""
    where = {c.checkpoint: str(Path(root) / c.checkpoint) if root is not None else c.checkpoint for c in cells}
    records = run_cells(cells, where, runner, terrain_sets, done_dir=done_dir)
    for c, r in zip(cells, records):
        if "error" in r.metrics:
            raise RuntimeError(f"{c.policy} on {c.engine} ({c.kind}) failed: {r.metrics['error']}")
    return records


def gait_unit(cfg: EnvConfig, episodes: int, terrains) -> dict:
    """The open-loop gait's evaluation as a unit (``terrains``: a list of Terrain)."""
    from skatesim.train.evaluation.evaluate import evaluate_gait

    return evaluate_gait(cfg, episodes=episodes, terrains=terrains)


def goal_run_dir(out: Path, rc: ReproduceConfig, seed: int) -> Path:
    """Part 3's run of ``seed``: the first of ``goal_seeds`` keeps the plain name parts 4-5 reuse."""
    base = Path(out) / "goal" / f"fs-cs_{rc.train_backend}"
    return base if seed == rc.goal_seeds[0] else base.with_name(f"{base.name}_s{seed}")


def part_goal(out: Path, rc: ReproduceConfig, runner: JobRunner) -> dict:
    """Part 3: fs-cs skate-to-goal trained on terrain once per seed of ``goal_seeds``, then
    each seed's policy (sampled and its mode) and the open-loop gait on the held-out terrains.
    The first seed's figures are the top-level keys; ``other_seeds`` holds the rest, one dict per seed."""
    from skatesim.terrain import load_terrain_set

    _say(f"goal: fs-cs skate-to-goal on terrain, {rc.goal_steps:,} steps, seeds {list(rc.goal_seeds)}")
    eng = rc.train_backend
    runs = [goal_run_dir(out, rc, seed) for seed in rc.goal_seeds]
    summaries = train_runs([(run, TrainConfig(env=goal_env_config(rc, eng), ppo=rc.ppo(eng), total_steps=rc.goal_steps,
                                              seed=seed, save_interval=25)) for run, seed in zip(runs, rc.goal_seeds)],
                           runner)
    index = heldout_terrain_set(out / "goal" / "terrains", rc)
    _say(f"goal: evaluating {len(runs)} policies and the open-loop gait on {rc.goal_terrains} held-out terrains")
    terrains = load_terrain_set(index)
    gait_cfg = goal_env_config(rc, eng).replace(seed=HELDOUT_EVAL_SEED,
                                                **({} if runner.in_process else {"num_threads": 1}))
    [gait] = runner.run([Unit("gait on the held-out terrains", gait_unit,
                              (gait_cfg, rc.goal_terrains, runner.put(terrains)), **unit_resources(eng))])
    cells = [Cell("goal", GOAL_CONTROLLERS[key], eng, str(run), eng, episodes=rc.goal_terrains,
                  seed=HELDOUT_EVAL_SEED, stochastic=stochastic, terrains="heldout", keep_episodes=True)
             for run in runs for key, stochastic in (("policy", True), ("policy_deterministic", False))]
    metrics = [r.metrics for r in _cells_or_raise(cells, runner, {"heldout": terrains})]
    seeds = [{"seed": seed, "run_dir": str(run), "train_wall_clock_s": s["wall_clock_s"],
              "policy": metrics[2 * i], "policy_deterministic": metrics[2 * i + 1]}
             for i, (seed, run, s) in enumerate(zip(rc.goal_seeds, runs, summaries))]
    head = seeds[0]
    return {"run_dir": head["run_dir"], "train_wall_clock_s": head["train_wall_clock_s"], "terrains": str(index),
            "policy": head["policy"], "policy_deterministic": head["policy_deterministic"], "gait": gait.value,
            "other_seeds": seeds[1:]}


def part_skates(out: Path, rc: ReproduceConfig, straight: dict) -> dict:
    """Part 4: one sampled fs-cs episode's skate offsets beside the gait's (in this process: a trace)."""
    from skatesim.openloop import run_openloop
    from skatesim.train.evaluation.evaluate import policy_controller, run_episodes
    from skatesim.train.ppo.policy import load_policy

    ck = latest_checkpoint(Path(straight["runs"][f"fs-cs-table_s{rc.seeds[0]}"]["run_dir"]))
    policy, vec = load_policy(ck, num_envs=1, seed=SKATES_TRACE_SEED)
    controller = policy_controller(policy, stochastic=True, seed=SKATES_TRACE_SEED)
    _, trace = run_episodes(vec.core, controller, record_skates=True)
    vec.close()
    gait = run_openloop("fs-cs", "mujoco", 750, record=True)
    t = np.array(trace["t"])
    keep = t <= 15.0
    return {"policy_t": t[keep].tolist(), "policy_offsets": np.array(trace["skates"])[keep].tolist(),
            "gait_t": gait.trajectory["t"].tolist(), "gait_offsets": gait.trajectory["skate_offsets"].tolist(),
            "gait_speed_mps": gait.mean_speed_mps}


def engine_policies(out: Path, rc: ReproduceConfig, straight: dict, goal: dict,
                    runner: JobRunner) -> list[tuple[str, str, Path]]:
    """Part 5's policies as (name, trained on, run dir), the new ones trained as units, all at once."""
    policies, jobs = engine_jobs(out, rc, straight, goal)
    _say(f"engines: training {', '.join(d.name for d, _ in jobs) or 'nothing new'}")
    train_runs(jobs, runner)
    return policies


def engine_jobs(out: Path, rc: ReproduceConfig, straight: dict, goal: dict) -> tuple[list, list]:
    """Part 5's policies as (name, trained on, run dir): ss skate-straight and fs-cs skate-to-goal
    per engine, reusing part 1's and part 3's runs (in ``train_backend``) where they are the same
    run; and the (run dir, TrainConfig) of the others."""
    workers = {"num_workers": rc.workers}  # PyBullet in process: spread its batches over processes
    policies, jobs = [], []
    for backend in rc.backends:
        same = f"ss_s{rc.seeds[0]}"
        if backend == rc.train_backend and rc.engine_straight_steps == rc.straight_steps and same in straight["runs"]:
            # the very same run (config, seed, steps) as part 1's first ss seed: reuse it
            policies.append(("straight_ss", backend, Path(straight["runs"][same]["run_dir"])))
        else:
            d = out / "engines" / f"straight_ss_{backend}"
            env = EnvConfig(system="ss", episode_length=rc.episode_length, **rc.env_kw(backend),
                            **(workers if backend == "pybullet" else {}))
            jobs.append((d, TrainConfig(env=env, ppo=rc.ppo(backend), total_steps=rc.engine_straight_steps,
                                        seed=rc.seeds[0], save_interval=25)))
            policies.append(("straight_ss", backend, d))
        if backend == rc.train_backend:
            policies.append(("goal_fs-cs", backend, Path(goal["run_dir"])))
            continue
        d = out / "engines" / f"goal_fs-cs_{backend}"
        jobs.append((d, TrainConfig(env=goal_env_config(rc, backend).replace(**(workers if backend == "pybullet" else {})),
                                    ppo=rc.ppo(backend), total_steps=rc.engine_goal_steps, save_interval=25)))
        policies.append(("goal_fs-cs", backend, d))
    return policies, jobs


def engine_cells(rc: ReproduceConfig, policies, goal: dict) -> list[Cell]:
    """Part 5's evaluations: every policy in every engine on its training distribution (matrix),
    at each friction and terrain amplitude (sweep), and the goal policies on part 3's held-out
    terrains (but part 3's own MuJoCo evaluation, reused)."""
    named = [(name, trained, str(run)) for name, trained, run in policies]
    cells = grid(named, rc.backends, kind="matrix", episodes=rc.engine_eval_episodes, seed=MATRIX_EVAL_SEED)
    cells += grid(named, rc.backends, {"friction": rc.sweep_frictions, "amplitude": rc.sweep_amplitudes},
                  episodes=rc.sweep_episodes, seed=SWEEP_EVAL_SEED)
    goals = [p for p in named if p[0].startswith("goal")]
    return cells + [c for c in grid(goals, rc.backends, kind="heldout", episodes=rc.goal_terrains, stochastic=True,
                                    seed=HELDOUT_EVAL_SEED, terrains="heldout")
                    if not (c.engine == rc.train_backend and Path(c.checkpoint) == Path(goal["run_dir"]))]


def part_engines(out: Path, rc: ReproduceConfig, straight: dict, goal: dict, runner: JobRunner) -> dict:
    """Part 5: train the per-engine policies, then the matrix, the sweep and the held-out
    evaluation as one sweep of cells (finished cells survive a kill)."""
    from skatesim.terrain import load_terrain_set

    policies = engine_policies(out, rc, straight, goal, runner)
    cells = engine_cells(rc, policies, goal)
    _say(f"engines: {len(cells)} evaluation cells")
    records = _cells_or_raise(cells, runner, {"heldout": load_terrain_set(goal["terrains"])},
                              done_dir=out / "engines" / ".cells")
    reused = [Record("heldout", name, trained, trained, metrics={k: v for k, v in goal["policy"].items()
                                                                  if k in METRICS}) for name, trained, run in policies
        if trained == rc.train_backend and Path(run) == Path(goal["run_dir"])]  # part 3 made this very evaluation
    held = [r for r in records if r.kind == "heldout"]
    rows = [r for r in records if r.kind != "heldout"] + _in_policy_order(reused + held, policies, rc.backends)
    return {"policies": {f"{n}_{b}": str(d) for n, b, d in policies}, "records": [r.to_dict() for r in rows],
            "pybullet_workers": rc.workers}


def _in_policy_order(rows: list[Record], policies, backends) -> list[Record]:
    """Held-out rows ordered as the policies, then the engines they were evaluated on."""
    order = {(n, b): k for k, (n, b, _) in enumerate(policies)}
    return sorted(rows, key=lambda r: (order[(r.policy, r.trained_on)], list(backends).index(r.evaluated_on)))


def _curve(run_dir) -> dict[str, list[float]]:
    """A run's progress.csv columns the figures use, as floats (empty cells NaN)."""
    import csv
    import math

    with open(Path(run_dir) / "progress.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    num = lambda v: float(v) if v not in ("", None) else math.nan  # noqa: E731
    return {k: [num(r[k]) for r in rows] for k in ("env_steps", "wall_clock_s", "mean_return", "mean_length")}


def part_amplitude(out: Path, rc: ReproduceConfig, straight: dict) -> dict:
    """The ss skate-straight policy (part 1, first seed) on ss and on fs-cs (zero-shot, IK)
    over the amplitude sweep, forward speed per amplitude in every engine (issue 17.4)."""
    from skatesim.train.evaluation.amplitude import amplitude_sweep

    run = straight["runs"][f"ss_s{rc.seeds[0]}"]["run_dir"]
    _say(f"amplitude: ss policy on ss and fs-cs over amplitudes {rc.sweep_amplitudes}, {rc.backends}")
    return {"policy": f"ss_s{rc.seeds[0]}", "rows": amplitude_sweep(run, rc.sweep_amplitudes, rc.backends,
                                                                    rc.sweep_episodes, workers=rc.workers)}


def part_records(rc: ReproduceConfig, results: dict) -> list[Record]:
    """The typed records of every finished part (what the results file holds)."""
    recs = []
    for name, r in results.get("straight", {}).get("runs", {}).items():
        recs.append(Record("training", name, rc.train_backend, metrics={**r, "curve": _curve(r["run_dir"])}))
    if "transfer" in results:
        tr = results["transfer"]
        recs.append(Record("transfer", "ss_to_fs-cs", rc.train_backend,
                           metrics={**tr, "curve": _curve(tr["run_dir"])}))
    if "goal" in results:
        env = goal_env_config(rc, rc.train_backend).to_dict()
        for key, name in GOAL_CONTROLLERS.items():
            if key in results["goal"]:
                trained = None if key == "gait" else rc.train_backend
                recs.append(Record("goal", name, trained, rc.train_backend, metrics={**results["goal"][key], "env": env}))
        for e in results["goal"].get("other_seeds", []):  # a results file of one seed has none
            for key in ("policy", "policy_deterministic"):
                recs.append(Record("goal", GOAL_CONTROLLERS[key], rc.train_backend, rc.train_backend, "seed",
                                   e["seed"], metrics={**e[key], "env": env, "run_dir": e["run_dir"],
                                                       "train_wall_clock_s": e["train_wall_clock_s"]}))
    if "skates" in results:
        recs.append(Record("skates", f"fs-cs-table_s{rc.seeds[0]}", rc.train_backend, rc.train_backend,
                           metrics=results["skates"]))
    recs += [Record.from_dict(r) for r in results.get("engines", {}).get("records", [])]
    amp = results.get("amplitude")
    if amp:  # one row per engine x system x amplitude; the system the ss policy ran on is in metrics
        recs += [Record("amplitude", amp["policy"], rc.train_backend, r["backend"], "amplitude", r["amplitude"],
                        metrics=r) for r in amp["rows"]]
    return recs


def reproduce(out, preset: str = "quick", backends: tuple[str, ...] | None = None,
              report_only: bool = False, jobs: int | None = None, address: str | None = None,
              device: str | None = None) -> Path:
    """Run (or finish) a reproduction and write its report; ``report_only``
    writes the report from the parts finished so far and runs nothing. Every unit
    runs on Ray: a local instance of ``jobs`` CPUs (default every core; 1: in this
    process, no Ray), or the cluster at ``address`` (or ``RAY_ADDRESS``). ``device``
    overrides the preset's Warp device."""
    rc = ReproduceConfig.preset(preset)
    if device is not None:
        rc = replace(rc, device=device)
    if backends:
        rc = replace(rc, backends=tuple(backends))
    if jobs is not None:
        rc = replace(rc, jobs=jobs)  # ReproduceConfig checks it
    out = Path(out)
    with hold_run_dir(out, "reproduction directory"):
        if preset == "quick":  # its own pipeline: live ss training and the shipped policies evaluated now
            return _reproduce_quick(out, report_only)
        return _reproduce_held(out, rc, report_only, address)


def _reproduce_held(out: Path, rc: ReproduceConfig, report_only: bool, address: str | None) -> Path:
    prev = out / "reproduce_config.json"
    if prev.is_file() and json.loads(prev.read_text())["name"] != rc.name:
        raise ValueError(f"'{out}' holds a '{json.loads(prev.read_text())['name']}' reproduction; "
                         f"use another --out for '{rc.name}'")
    atomic_write_bytes(prev, json.dumps(asdict(rc), indent=1).encode())
    timings = _done(out, "timings") or {}
    results = {}
    address = address or os.environ.get("RAY_ADDRESS") or None
    runner = JobRunner(address=address, num_cpus=rc.jobs, in_process=rc.jobs == 1 and not address)
    steps = [("straight", lambda: part_straight(out, rc, runner)),
             ("transfer", lambda: part_transfer(out, rc, results["straight"], runner)),
             ("goal", lambda: part_goal(out, rc, runner)),
             ("skates", lambda: part_skates(out, rc, results["straight"])),
             ("engines", lambda: part_engines(out, rc, results["straight"], results["goal"], runner)),
             ("amplitude", lambda: part_amplitude(out, rc, results["straight"]))]
    with runner:  # Ray starts with the first unit: --report-only starts nothing
        for part, fn in steps:
            done = _done(out, part)
            if report_only:
                if done is not None:
                    results[part] = done
                continue
            if done is not None:
                _say(f"{part}: already done, skipped")
                results[part] = done
                continue
            # every attempt counts: a heartbeat keeps the part's time on disk while it runs,
            # so the time of an attempt a kill ended is in the sum too
            t0, before = time.perf_counter(), timings.get(part, 0.0)
            with every(2.0, lambda: _finish(out, "timings", {**timings, part: before + time.perf_counter() - t0})):
                results[part] = _finish(out, part, fn())
            timings[part] = before + time.perf_counter() - t0
            _finish(out, "timings", timings)
    Results(asdict(rc), timings, tuple(part_records(rc, results))).save(out)
    from skatesim.train.report.markdown import write_report

    path = write_report(out)
    _say(f"report written: {path}")
    return path


def _reproduce_quick(out: Path, report_only: bool) -> Path:
    """`reproduce --quick` (train/experiments/quick.py): trains ss live, evaluates the shipped policies now."""
    from skatesim.train.experiments.quick import QuickConfig, run_quick
    from skatesim.train.report.quick import write_quick_report

    qc = QuickConfig()
    prev = out / "reproduce_config.json"
    if prev.is_file() and json.loads(prev.read_text())["name"] != "quick":
        raise ValueError(f"'{out}' holds a '{json.loads(prev.read_text())['name']}' reproduction; "
                         f"use another --out for 'quick'")
    atomic_write_bytes(prev, json.dumps({"name": "quick", **asdict(qc)}, indent=1).encode())
    results, walls = run_quick(out, qc, report_only=report_only)
    path = write_quick_report(out, qc, results, walls)
    _say(f"report written: {path}")
    return path
