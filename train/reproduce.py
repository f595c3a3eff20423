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
5. engines    policies trained in MuJoCo and in PyBullet, each evaluated in both
              (2 x 2), and a friction / terrain-amplitude mismatch sweep
6. report     DIR/report.md with every figure and the tables holding the same numbers
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from skatesim.envs.config import EnvConfig
from skatesim.train.config import TrainConfig
from skatesim.train.runner import atomic_write_bytes, latest_checkpoint, train


@dataclass(frozen=True)
class ReproduceConfig:
    """Sizes of every part; the presets are ``smoke``, ``quick`` and ``full``."""

    name: str = "full"
    seeds: tuple[int, ...] = (0, 1, 2)
    straight_steps: int = 1_000_000
    ik_mode_steps: int = 1_000_000  # fs-cs function / cache runs (one seed)
    transfer_steps: int = 200_000
    goal_steps: int = 2_000_000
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
    # processes per PyBullet batch (None: one per core); results do not depend on it
    pybullet_workers: int | None = None
    # part 1's independent runs trained this many at a time, each on one core (None:
    # one per core); 1: one after another, each using every core for physics
    jobs: int | None = None

    @property
    def processes(self) -> int:
        return int(self.jobs or os.cpu_count() or 1)

    @property
    def workers(self) -> int:
        return int(self.pybullet_workers or os.cpu_count() or 1)

    @classmethod
    def preset(cls, name: str) -> "ReproduceConfig":
        if name == "full":
            return cls()
        if name == "quick":
            # 300-step episodes so that short runs still complete episodes (curves have points)
            return cls(name="quick", seeds=(0, 1), straight_steps=49_152, ik_mode_steps=24_576,
                       transfer_steps=20_480, goal_steps=102_400, goal_terrains=10, engine_straight_steps=30_720,
                       engine_goal_steps=20_480, engine_eval_episodes=4, sweep_frictions=(0.3, 0.75, 1.2),
                       sweep_amplitudes=(0.0, 0.1, 0.25), sweep_episodes=2, num_envs=32, episode_length=300)
        if name == "smoke":
            return cls(name="smoke", seeds=(0,), straight_steps=1024, ik_mode_steps=512, transfer_steps=512,
                       goal_steps=1024, goal_terrains=2, engine_straight_steps=512, engine_goal_steps=512,
                       engine_eval_episodes=1, sweep_frictions=(0.5, 1.0), sweep_amplitudes=(0.0, 0.2),
                       sweep_episodes=1, num_envs=8, episode_length=50)
        raise ValueError(f"unknown preset '{name}'; choose smoke, quick or full")


def _done(out: Path, part: str) -> dict | None:
    p = out / "parts" / f"{part}.json"
    return json.loads(p.read_text()) if p.is_file() else None


def _finish(out: Path, part: str, result: dict) -> dict:
    (out / "parts").mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(out / "parts" / f"{part}.json", json.dumps(result, indent=1).encode())
    return result


def _train_run(run_dir: Path, cfg: TrainConfig) -> dict:
    """Train, or resume a run a kill interrupted, or return a finished run's summary."""
    resume = latest_checkpoint(run_dir) is not None
    t0 = time.perf_counter()
    summary = train(cfg, run_dir, resume=resume, quiet=False, label=Path(run_dir).name)
    summary["session_wall_s"] = time.perf_counter() - t0
    return summary


def _exit_with_parent(parent: int) -> None:
    """A killed reproduce must not leave runs training on: they would race the resumed one."""
    import threading

    def watch():
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)
    threading.Thread(target=watch, daemon=True).start()


def _train_job(run_dir: str, cfg: TrainConfig, parent: int) -> dict:
    """One run in a worker process of its own, on one core (one torch and one MuJoCo thread)."""
    import torch

    _exit_with_parent(parent)
    torch.set_num_threads(1)
    return _train_run(Path(run_dir), cfg)


def _train_many(jobs: list[tuple[Path, TrainConfig]], processes: int) -> list[dict]:
    """Independent runs, ``processes`` at a time (each on one core), or one after another."""
    if processes <= 1 or len(jobs) <= 1:
        return [_train_run(d, c) for d, c in jobs]
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(processes, mp_context=mp.get_context("spawn")) as pool:
        futures = [pool.submit(_train_job, str(d), replace(c, env=c.env.replace(num_threads=1)), os.getpid())
                   for d, c in jobs]
        return [f.result() for f in futures]


def _say(msg: str) -> None:
    print(f"[reproduce] {msg}", flush=True)


def part_straight(out: Path, rc: ReproduceConfig) -> dict:
    specs = [(s, "table", seed, rc.straight_steps) for s in ("ss", "fs-cs", "fs-js") for seed in rc.seeds]
    specs += [("fs-cs", mode, rc.seeds[0], rc.ik_mode_steps) for mode in ("function", "cache")]
    names, jobs = [], []
    for system, ik, seed, steps in specs:
        name = f"{system}-{ik}_s{seed}" if system == "fs-cs" else f"{system}_s{seed}"
        env = EnvConfig(system=system, ik_mode=ik, num_envs=rc.num_envs, episode_length=rc.episode_length)
        names.append(name)
        jobs.append((out / "straight" / name, TrainConfig(env=env, total_steps=steps, seed=seed, save_interval=25)))
    _say(f"straight: {len(jobs)} runs ({', '.join(names)}), {rc.processes} at a time")
    runs = {}
    for (system, ik, seed, _), name, (d, _), s in zip(specs, names, jobs, _train_many(jobs, rc.processes)):
        runs[name] = {"system": system, "ik": ik if system == "fs-cs" else None, "seed": seed,
                      "run_dir": str(d), "wall_clock_s": s["wall_clock_s"],
                      "final_mean_return": s["mean_return"], "final_mean_length": s["mean_length"]}
    return {"runs": runs, "jobs": rc.processes}


def part_transfer(out: Path, rc: ReproduceConfig, straight: dict) -> dict:
    from skatesim.train.evaluate import evaluate

    src = latest_checkpoint(Path(straight["runs"][f"ss_s{rc.seeds[0]}"]["run_dir"]))
    _say(f"transfer: {src} -> fs-cs, {rc.transfer_steps:,} steps")
    episodes = 8 if rc.name != "smoke" else 1
    on_ss = evaluate(src, episodes=episodes, seed=77)
    on_fs = evaluate(src, episodes=episodes, seed=77, overrides={"system": "fs-cs", "ik_mode": "table"})
    env = EnvConfig(system="fs-cs", ik_mode="table", num_envs=rc.num_envs, episode_length=rc.episode_length)
    cfg = TrainConfig(env=env, total_steps=rc.transfer_steps, seed=rc.seeds[0], init_from=str(src), save_interval=25)
    s = _train_run(out / "transfer" / "ss_to_fs-cs", cfg)
    return {"source": str(src), "ss_policy_on_ss_return": on_ss["mean_return"],
            "ss_policy_on_fscs_return_before_training": on_fs["mean_return"],
            "run_dir": str(out / "transfer" / "ss_to_fs-cs"), "final_mean_return": s["mean_return"]}


def goal_env_config(rc: ReproduceConfig, backend: str) -> EnvConfig:
    """Part 3's (and part 5's) skate-to-goal training environment: the paper's terrain."""
    return EnvConfig.for_task("skate-to-goal", system="fs-cs", ik_mode="table", backend=backend,
                              num_envs=rc.num_envs, episode_length=rc.episode_length)


def heldout_terrain_set(directory: Path, rc: ReproduceConfig) -> Path:
    """Part 3's evaluation terrains (amplitude [0, 0.2] m, mu [0.5, 1], seeds unused in
    training), made in ``directory`` unless already there; returns its index.json."""
    from skatesim.terrain import generate_terrain_set

    index = Path(directory) / "index.json"
    if not index.is_file():
        generate_terrain_set(index.parent, rc.goal_terrains, rc.goal_terrain_seed, amplitude=(0.0, 0.2),
                             friction=(0.5, 1.0), mesh_format="obj")
    return index


def part_goal(out: Path, rc: ReproduceConfig) -> dict:
    from skatesim.train.evaluate import evaluate, evaluate_gait

    _say(f"goal: fs-cs skate-to-goal on terrain, {rc.goal_steps:,} steps")
    run = out / "goal" / "fs-cs_mujoco"
    s = _train_run(run, TrainConfig(env=goal_env_config(rc, "mujoco"), total_steps=rc.goal_steps, seed=0,
                                    save_interval=25))
    index = heldout_terrain_set(out / "goal" / "terrains", rc)
    _say(f"goal: evaluating policy and open-loop gait on {rc.goal_terrains} held-out terrains")
    pol = evaluate(run, episodes=rc.goal_terrains, terrains=index, stochastic=True, seed=0)  # as the paper
    det = evaluate(run, episodes=rc.goal_terrains, terrains=index, stochastic=False, seed=0)  # its mode
    gait = evaluate_gait(goal_env_config(rc, "mujoco").replace(seed=0), episodes=rc.goal_terrains, terrains=index)
    return {"run_dir": str(run), "train_wall_clock_s": s["wall_clock_s"], "terrains": str(index),
            "policy": pol, "policy_deterministic": det, "gait": gait}


def part_skates(out: Path, rc: ReproduceConfig, straight: dict) -> dict:
    from skatesim.openloop import run_openloop
    from skatesim.train.evaluate import policy_controller, run_episodes
    from skatesim.train.policy import load_policy

    ck = latest_checkpoint(Path(straight["runs"][f"fs-cs-table_s{rc.seeds[0]}"]["run_dir"]))
    policy, vec = load_policy(ck, num_envs=1, seed=5)
    _, trace = run_episodes(vec.core, policy_controller(policy, stochastic=True, seed=5), record_skates=True)
    vec.close()
    gait = run_openloop("fs-cs", "mujoco", 750, record=True)
    t = np.array(trace["t"])
    keep = t <= 15.0
    return {"policy_t": t[keep].tolist(), "policy_offsets": np.array(trace["skates"])[keep].tolist(),
            "gait_t": gait.trajectory["t"].tolist(), "gait_offsets": gait.trajectory["skate_offsets"].tolist(),
            "gait_speed_mps": gait.mean_speed_mps}


def part_engines(out: Path, rc: ReproduceConfig, straight: dict, goal: dict) -> dict:
    from skatesim.train.evaluate import evaluate

    def workers(backend):  # PyBullet steps on one core: spread its batches over processes
        return {"num_workers": rc.workers if backend == "pybullet" else 1}

    policies = {}
    for backend in rc.backends:
        name = f"straight_ss_{backend}"
        same = f"ss_s{rc.seeds[0]}"
        if backend == "mujoco" and rc.engine_straight_steps == rc.straight_steps and same in straight["runs"]:
            # the very same run (config, seed, steps) as part 1's first ss seed: reuse it
            policies[name] = Path(straight["runs"][same]["run_dir"])
        else:
            _say(f"engines: ss skate-straight trained on {backend}")
            d = out / "engines" / name
            _train_run(d, TrainConfig(env=EnvConfig(system="ss", backend=backend, num_envs=rc.num_envs,
                                                    episode_length=rc.episode_length, **workers(backend)),
                                      total_steps=rc.engine_straight_steps, seed=rc.seeds[0], save_interval=25))
            policies[name] = d
        name = f"goal_fs-cs_{backend}"
        if backend == "mujoco":
            policies[name] = Path(goal["run_dir"])
            continue
        _say(f"engines: fs-cs skate-to-goal trained on {backend}")
        d = out / "engines" / name
        _train_run(d, TrainConfig(env=goal_env_config(rc, backend).replace(**workers(backend)),
                                  total_steps=rc.engine_goal_steps, save_interval=25))
        policies[name] = d
    matrix = {}
    for name, run in policies.items():
        for backend in rc.backends:
            _say(f"engines: {name} evaluated on {backend}")
            r = evaluate(run, backend=backend, episodes=rc.engine_eval_episodes, seed=11, overrides=workers(backend))
            matrix[f"{name}|{backend}"] = {k: r[k] for k in ("mean_return", "mean_forward_speed_mps",
                                                              "success_rate", "fell_rate") if k in r}
    sweep = {}
    for name, run in policies.items():
        for backend in rc.backends:
            _say(f"engines: {name} on {backend}, friction and amplitude sweep")
            for mu in rc.sweep_frictions:
                r = evaluate(run, backend=backend, episodes=rc.sweep_episodes, seed=21,
                             overrides={"friction_range": (mu, mu), **workers(backend)})
                sweep[f"{name}|{backend}|friction|{mu}"] = _sweep_value(r)
            for amp in rc.sweep_amplitudes:
                r = evaluate(run, backend=backend, episodes=rc.sweep_episodes, seed=21,
                             overrides={"terrain_amplitude": max(amp, 1e-6), "terrain_amplitude_range": None,
                                        **workers(backend)})
                sweep[f"{name}|{backend}|amplitude|{amp}"] = _sweep_value(r)
    heldout = {}  # the goal policies on part 3's held-out terrains, in both engines (one env per terrain)
    for name, run in policies.items():
        if name.startswith("goal"):
            for backend in rc.backends:
                if backend == "mujoco" and Path(run) == Path(goal["run_dir"]):
                    r = goal["policy"]  # part 3 made this very evaluation
                else:
                    _say(f"engines: {name} on the {rc.goal_terrains} held-out terrains, {backend}")
                    r = evaluate(run, backend=backend, episodes=rc.goal_terrains, terrains=goal["terrains"],
                                 stochastic=True, seed=0)
                heldout[f"{name}|{backend}"] = {"successes": r["successes"], "episodes": r["episodes"],
                                                "fell_rate": r["fell_rate"]}
    return {"policies": {k: str(v) for k, v in policies.items()}, "matrix": matrix, "sweep": sweep,
            "heldout": heldout, "pybullet_workers": rc.workers}


def part_amplitude(out: Path, rc: ReproduceConfig, straight: dict) -> dict:
    """The ss skate-straight policy (part 1, first seed) on ss and on fs-cs (zero-shot, IK)
    over the amplitude sweep, forward speed per amplitude in every engine (issue 17.4)."""
    from skatesim.train.amplitude import amplitude_sweep

    run = straight["runs"][f"ss_s{rc.seeds[0]}"]["run_dir"]
    _say(f"amplitude: ss policy on ss and fs-cs over amplitudes {rc.sweep_amplitudes}, {rc.backends}")
    return {"policy": run, "rows": amplitude_sweep(run, rc.sweep_amplitudes, rc.backends, rc.sweep_episodes,
                                                   workers=rc.workers)}


def _sweep_value(r: dict) -> dict:
    return {"speed": r["mean_forward_speed_mps"], "success": r.get("success_rate"), "return": r["mean_return"]}


def reproduce(out, preset: str = "quick", backends: tuple[str, ...] | None = None,
              report_only: bool = False, jobs: int | None = None) -> Path:
    """Run (or finish) a reproduction and write its report; ``report_only``
    writes the report from the parts finished so far and runs nothing;
    ``jobs`` trains part 1's runs that many at a time."""
    rc = ReproduceConfig.preset(preset)
    if backends:
        rc = replace(rc, backends=tuple(backends))
    if jobs is not None:
        if not (isinstance(jobs, int) and jobs >= 1):
            raise ValueError(f"jobs must be a positive integer, got {jobs!r}")
        rc = replace(rc, jobs=jobs)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if preset == "quick":  # its own pipeline: live ss training and the shipped policies evaluated now
        return _reproduce_quick(out, report_only)
    prev = out / "reproduce_config.json"
    if prev.is_file() and json.loads(prev.read_text())["name"] != rc.name:
        raise ValueError(f"'{out}' holds a '{json.loads(prev.read_text())['name']}' reproduction; "
                         f"use another --out for '{rc.name}'")
    atomic_write_bytes(prev, json.dumps(asdict(rc), indent=1).encode())
    timings = _done(out, "timings") or {}
    results = {}
    steps = [("straight", lambda: part_straight(out, rc)),
             ("transfer", lambda: part_transfer(out, rc, results["straight"])),
             ("goal", lambda: part_goal(out, rc)),
             ("skates", lambda: part_skates(out, rc, results["straight"])),
             ("engines", lambda: part_engines(out, rc, results["straight"], results["goal"])),
             ("amplitude", lambda: part_amplitude(out, rc, results["straight"]))]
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
        t0 = time.perf_counter()
        results[part] = _finish(out, part, fn())
        timings[part] = timings.get(part, 0.0) + time.perf_counter() - t0
        _finish(out, "timings", timings)
    from skatesim.train.report import write_report

    path = write_report(out, rc, results, timings)
    _say(f"report written: {path}")
    return path


def _reproduce_quick(out: Path, report_only: bool) -> Path:
    """`reproduce --quick` (train/quick.py): trains ss live, evaluates the shipped policies now."""
    from skatesim.train.quick import QuickConfig, run_quick
    from skatesim.train.quick_report import write_quick_report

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
