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
from skatesim.train.results import GOAL_CONTROLLERS, Record, Results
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


# named seeds: each evaluation draws its own stream, whatever ran before it
TRANSFER_EVAL_SEED = 77  # part 2: the ss policy evaluated on ss and on fs-cs
SKATES_TRACE_SEED = 5  # part 4: the sampled fs-cs policy whose skates are traced
MATRIX_EVAL_SEED = 11  # part 5: the train-engine x eval-engine matrix
SWEEP_EVAL_SEED = 21  # part 5: the friction / amplitude mismatch sweep
HELDOUT_EVAL_SEED = 0  # parts 3 and 5: the held-out terrains (per-terrain seeds follow from it)
GOAL_TRAIN_SEED = 0  # part 3: the MuJoCo skate-to-goal run
STRAIGHT_BACKEND = "mujoco"  # parts 1, 2 and 4 train and run in MuJoCo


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


def train_runs(jobs: list[tuple[Path, TrainConfig]], processes: int) -> list[dict]:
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
        env = EnvConfig(system=system, ik_mode=ik, backend=STRAIGHT_BACKEND, num_envs=rc.num_envs,
                        episode_length=rc.episode_length)
        names.append(name)
        jobs.append((out / "straight" / name, TrainConfig(env=env, total_steps=steps, seed=seed, save_interval=25)))
    _say(f"straight: {len(jobs)} runs ({', '.join(names)}), {rc.processes} at a time")
    runs = {}
    for (system, ik, seed, _), name, (d, _), s in zip(specs, names, jobs, train_runs(jobs, rc.processes)):
        runs[name] = {"system": system, "ik": ik if system == "fs-cs" else None, "seed": seed,
                      "run_dir": str(d), "wall_clock_s": s["wall_clock_s"],
                      "final_mean_return": s["mean_return"], "final_mean_length": s["mean_length"]}
    return {"runs": runs, "jobs": rc.processes}


def part_transfer(out: Path, rc: ReproduceConfig, straight: dict) -> dict:
    from skatesim.train.evaluate import evaluate

    src = latest_checkpoint(Path(straight["runs"][f"ss_s{rc.seeds[0]}"]["run_dir"]))
    _say(f"transfer: {src} -> fs-cs, {rc.transfer_steps:,} steps")
    episodes = 8 if rc.name != "smoke" else 1
    on_ss = evaluate(src, episodes=episodes, seed=TRANSFER_EVAL_SEED)
    on_fs = evaluate(src, episodes=episodes, seed=TRANSFER_EVAL_SEED, overrides={"system": "fs-cs", "ik_mode": "table"})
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
    s = _train_run(run, TrainConfig(env=goal_env_config(rc, "mujoco"), total_steps=rc.goal_steps, seed=GOAL_TRAIN_SEED,
                                    save_interval=25))
    index = heldout_terrain_set(out / "goal" / "terrains", rc)
    _say(f"goal: evaluating policy and open-loop gait on {rc.goal_terrains} held-out terrains")
    held = {"episodes": rc.goal_terrains, "terrains": index, "seed": HELDOUT_EVAL_SEED}
    pol = evaluate(run, stochastic=True, **held)  # as the paper
    det = evaluate(run, stochastic=False, **held)  # its mode
    gait = evaluate_gait(goal_env_config(rc, "mujoco").replace(seed=HELDOUT_EVAL_SEED), episodes=rc.goal_terrains,
                         terrains=index)
    return {"run_dir": str(run), "train_wall_clock_s": s["wall_clock_s"], "terrains": str(index),
            "policy": pol, "policy_deterministic": det, "gait": gait}


def part_skates(out: Path, rc: ReproduceConfig, straight: dict) -> dict:
    from skatesim.openloop import run_openloop
    from skatesim.train.evaluate import policy_controller, run_episodes
    from skatesim.train.policy import load_policy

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


def _workers(rc: ReproduceConfig, backend: str) -> dict:
    """PyBullet steps on one core: spread its batches over processes."""
    return {"num_workers": rc.workers if backend == "pybullet" else 1}


def engine_policies(out: Path, rc: ReproduceConfig, straight: dict, goal: dict) -> list[tuple[str, str, Path]]:
    """Part 5's policies as (name, trained on, run dir): ss skate-straight and fs-cs skate-to-goal
    per engine, reusing part 1's and part 3's MuJoCo runs where they are the same run."""
    policies = []
    for backend in rc.backends:
        same = f"ss_s{rc.seeds[0]}"
        if backend == "mujoco" and rc.engine_straight_steps == rc.straight_steps and same in straight["runs"]:
            # the very same run (config, seed, steps) as part 1's first ss seed: reuse it
            policies.append(("straight_ss", backend, Path(straight["runs"][same]["run_dir"])))
        else:
            _say(f"engines: ss skate-straight trained on {backend}")
            d = out / "engines" / f"straight_ss_{backend}"
            env = EnvConfig(system="ss", backend=backend, num_envs=rc.num_envs, episode_length=rc.episode_length,
                            **_workers(rc, backend))
            _train_run(d, TrainConfig(env=env, total_steps=rc.engine_straight_steps, seed=rc.seeds[0],
                                      save_interval=25))
            policies.append(("straight_ss", backend, d))
        if backend == "mujoco":
            policies.append(("goal_fs-cs", backend, Path(goal["run_dir"])))
            continue
        _say(f"engines: fs-cs skate-to-goal trained on {backend}")
        d = out / "engines" / f"goal_fs-cs_{backend}"
        _train_run(d, TrainConfig(env=goal_env_config(rc, backend).replace(**_workers(rc, backend)),
                                  total_steps=rc.engine_goal_steps, save_interval=25))
        policies.append(("goal_fs-cs", backend, d))
    return policies


def engine_matrix(rc: ReproduceConfig, policies) -> list[Record]:
    """Every part 5 policy evaluated in every engine, on its training distribution."""
    from skatesim.train.evaluate import evaluate

    rows = []
    for name, trained, run in policies:
        for backend in rc.backends:
            _say(f"engines: {name}_{trained} evaluated on {backend}")
            r = evaluate(run, backend=backend, episodes=rc.engine_eval_episodes, seed=MATRIX_EVAL_SEED,
                         overrides=_workers(rc, backend))
            rows.append(Record("matrix", name, trained, backend, metrics={
                k: r[k] for k in ("mean_return", "mean_forward_speed_mps", "success_rate", "fell_rate") if k in r}))
    return rows


def mismatch_sweep(rc: ReproduceConfig, policies) -> list[Record]:
    """Every part 5 policy in every engine at each friction and each terrain amplitude."""
    from skatesim.train.evaluate import evaluate

    knobs = [("friction", mu, {"friction_range": (mu, mu)}) for mu in rc.sweep_frictions]
    knobs += [("amplitude", amp, {"terrain_amplitude": max(amp, 1e-6), "terrain_amplitude_range": None})
              for amp in rc.sweep_amplitudes]
    rows = []
    for name, trained, run in policies:
        for backend in rc.backends:
            _say(f"engines: {name}_{trained} on {backend}, friction and amplitude sweep")
            for knob, value, overrides in knobs:
                r = evaluate(run, backend=backend, episodes=rc.sweep_episodes, seed=SWEEP_EVAL_SEED,
                             overrides={**overrides, **_workers(rc, backend)})
                rows.append(Record("sweep", name, trained, backend, knob, value, {
                    "speed": r["mean_forward_speed_mps"], "success": r.get("success_rate"),
                    "return": r["mean_return"]}))
    return rows


def heldout_evaluation(rc: ReproduceConfig, policies, goal: dict) -> list[Record]:
    """The goal policies on part 3's held-out terrains, in both engines (one env per terrain)."""
    from skatesim.train.evaluate import evaluate

    rows = []
    for name, trained, run in policies:
        if not name.startswith("goal"):
            continue
        for backend in rc.backends:
            if backend == "mujoco" and Path(run) == Path(goal["run_dir"]):
                r = goal["policy"]  # part 3 made this very evaluation
            else:
                _say(f"engines: {name}_{trained} on the {rc.goal_terrains} held-out terrains, {backend}")
                r = evaluate(run, backend=backend, episodes=rc.goal_terrains, terrains=goal["terrains"],
                             stochastic=True, seed=HELDOUT_EVAL_SEED)
            rows.append(Record("heldout", name, trained, backend, metrics={
                "successes": r["successes"], "episodes": r["episodes"], "fell_rate": r["fell_rate"]}))
    return rows


def part_engines(out: Path, rc: ReproduceConfig, straight: dict, goal: dict) -> dict:
    """Part 5: train the per-engine policies, then the matrix, the sweep and the held-out evaluation."""
    policies = engine_policies(out, rc, straight, goal)
    records = engine_matrix(rc, policies) + mismatch_sweep(rc, policies) + heldout_evaluation(rc, policies, goal)
    return {"policies": {f"{n}_{b}": str(d) for n, b, d in policies}, "records": [r.to_dict() for r in records],
            "pybullet_workers": rc.workers}


def _curve(run_dir) -> dict[str, list[float]]:
    """A run's progress.csv columns the figures use, as floats (empty cells NaN)."""
    import csv
    import math

    with open(Path(run_dir) / "progress.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    num = lambda v: float(v) if v not in ("", None) else math.nan  # noqa: E731
    return {k: [num(r[k]) for r in rows] for k in ("env_steps", "wall_clock_s", "mean_return", "mean_length")}


def part_records(rc: ReproduceConfig, results: dict) -> list[Record]:
    """The typed records of every finished part (what the results file holds)."""
    recs = []
    for name, r in results.get("straight", {}).get("runs", {}).items():
        recs.append(Record("training", name, STRAIGHT_BACKEND, metrics={**r, "curve": _curve(r["run_dir"])}))
    if "transfer" in results:
        tr = results["transfer"]
        recs.append(Record("transfer", "ss_to_fs-cs", STRAIGHT_BACKEND,
                           metrics={**tr, "curve": _curve(tr["run_dir"])}))
    if "goal" in results:
        env = goal_env_config(rc, "mujoco").to_dict()
        for key, name in GOAL_CONTROLLERS.items():
            if key in results["goal"]:
                trained = None if key == "gait" else "mujoco"
                recs.append(Record("goal", name, trained, "mujoco", metrics={**results["goal"][key], "env": env}))
    if "skates" in results:
        recs.append(Record("skates", f"fs-cs-table_s{rc.seeds[0]}", STRAIGHT_BACKEND, STRAIGHT_BACKEND,
                           metrics=results["skates"]))
    recs += [Record.from_dict(r) for r in results.get("engines", {}).get("records", [])]
    return recs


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
             ("engines", lambda: part_engines(out, rc, results["straight"], results["goal"]))]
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
    Results(asdict(rc), timings, tuple(part_records(rc, results))).save(out)
    from skatesim.train.report import write_report

    path = write_report(out)
    _say(f"report written: {path}")
    return path
