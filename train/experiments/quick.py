"""`skatesim reproduce --quick`: what a laptop shows in minutes, and claims that hold.

Two kinds of numbers, and every claims row says which it rests on:

- trained now: ss skate-straight trained live with the full run's config and
  seed (its first iterations are the full run's, bit for bit on MuJoCo) until
  past the point where it first out-skates the open-loop gait; its checkpoints'
  speeds against the gait's; training throughput of each system, timed now;
- shipped policy, evaluated now: the full run's final policies
  (``skatesim/pretrained``) evaluated with today's code in both engines (a
  claim whose policy this build does not ship is reported as not measured): skate
  to goal on the full run's 100 held-out terrains against the open-loop gait,
  the goal policies trained in MuJoCo and in PyBullet each in both engines (the 2x2
  cross-engine matrix), the transfer row, the amplitude sweep;
- curve from the full run: the shipped progress.csv files.

A claim whose numbers cannot decide it (a difference inside two standard
errors of the episodes) is marked undecided, not "no". The independent tasks run
on ``processes`` worker processes (one core each), longest first; each leaves
``parts/quick/<task>.json`` and is not recomputed when the command is run again.
"""
from __future__ import annotations

import json
import os
import shutil
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from skatesim import pretrained
from skatesim.train.report.sources import (FSCS, FSJS, GOAL, GOAL_PYBULLET, SS, TRANSFER, read_curve, shipped)



@dataclass(frozen=True)
class QuickConfig:
    """Sizes of the quick reproduction (the defaults fit 10 minutes on 2 cores)."""

    # 201 PPO iterations of 2,048 steps: up to the first checkpoint of seed 0 that out-skates
    # the gait in the full run (iteration 200; checkpoints every 25 iterations)
    ss_steps: int = 411_648
    ss_seed: int = 0
    speed_episodes: int = 2  # deterministic episodes per checkpoint speed
    straight_episodes: int = 4  # shipped straight policies, per engine
    goal_terrains: int = 100  # the full run's held-out set (seed 10000), MuJoCo
    goal_terrain_seed: int = 10_000
    # PyBullet steps one terrain at about 100 control steps/s: the goal policy's
    # cross-engine row uses the first 30 held-out terrains, paired with MuJoCo's
    engine_terrains: int = 30
    amplitudes: tuple[float, ...] = (0.0, 0.1, 0.2, 0.25)
    amplitude_episodes: int = 3
    timing_iterations: int = 4  # per system, for the throughput rows (the first is not timed)
    processes: int = 2


# ---- the tasks (top-level functions: each runs in a worker process of its own) ----

def task_ss_live(out: str, qc: dict) -> dict:
    """Train ss as the full run did (same config and seed, fewer steps); each checkpoint's
    deterministic speed and the gait's on the same seeded episodes."""
    from skatesim.train.ppo.config import TrainConfig
    from skatesim.train.evaluation.evaluate import evaluate, evaluate_gait
    from skatesim.train.ppo.training import train
    from skatesim.train.runs.checkpoints import checkpoint_meta, latest_checkpoint, load_checkpoint

    full = TrainConfig.from_dict(pretrained.manifest(SS)["training_config"])
    cfg = TrainConfig(env=full.env.replace(num_threads=1), ppo=full.ppo, total_steps=qc["ss_steps"],
                      seed=qc["ss_seed"], save_interval=full.save_interval)
    run = Path(out) / "ss_live"
    t0 = time.perf_counter()
    train(cfg, run, resume=latest_checkpoint(run) is not None, quiet=False, label="quick ss")
    wall = time.perf_counter() - t0
    points = []
    for ck in sorted((run / "checkpoints").glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[1])):
        meta = checkpoint_meta(load_checkpoint(ck))
        r = evaluate(ck, episodes=qc["speed_episodes"], seed=0)
        points.append({"iteration": meta["iteration"], "env_steps": meta["env_steps"],
                       "wall_clock_s": meta["wall_clock_s"], "return": r["mean_return"], **_speed(r)})
    gait = evaluate_gait(cfg.env.replace(seed=0), episodes=qc["speed_episodes"])
    return {"run_dir": str(run), "train_session_s": wall, "checkpoints": points, "gait": _speed(gait),
            "curve": read_curve(run / "progress.csv")}


def _speed(r: dict) -> dict:
    s = [e["forward_speed_mps"] for e in r["per_episode"]]
    return {"speed": float(np.mean(s)), "speed_std": float(np.std(s)), "episodes": len(s)}


def task_timing(out: str, qc: dict) -> dict:
    """Training env steps/s of each system (and fs-cs with live IK), timed now, one after another."""
    from skatesim.envs.config import EnvConfig
    from skatesim.train.ppo.config import TrainConfig
    from skatesim.train.ppo.training import train

    rates = {}
    for label, system, ik in (("ss", "ss", "table"), ("fs-cs (table)", "fs-cs", "table"), ("fs-js", "fs-js", "table"),
                              ("fs-cs (function)", "fs-cs", "function")):
        env = EnvConfig(system=system, ik_mode=ik, num_envs=64, num_threads=1)
        cfg = TrainConfig(env=env, total_steps=qc["timing_iterations"] * 2048, save_interval=1000)
        d = Path(out) / "timing" / label.replace(" ", "").replace("(", "-").replace(")", "")
        shutil.rmtree(d, ignore_errors=True)
        train(cfg, d, quiet=True)
        c = read_curve(d / "progress.csv")  # per iteration after the first: no start-up in the rates
        rates[label] = (np.diff(c["env_steps"]) / np.diff(c["wall_clock_s"])).tolist()
    return {"steps_per_s_per_iteration": rates, "iterations": qc["timing_iterations"]}


def task_straight(out: str, qc: dict, backend: str) -> dict:
    """The three shipped skate-straight policies, deterministic, in ``backend``."""
    from skatesim.train.evaluation.evaluate import evaluate

    res = {}
    for name in filter(shipped, (SS, FSCS, FSJS)):
        r = evaluate(pretrained.PREFIX + name, backend=backend, episodes=qc["straight_episodes"], seed=11)
        res[name] = _brief(r)
    return res


def task_transfer(out: str, qc: dict) -> dict:
    """The transfer row: the shipped ss policy on ss and on fs-cs (zero-shot), the shipped
    transfer policy on fs-cs; deterministic, MuJoCo, as part 2 of the full run."""
    from skatesim.train.evaluation.evaluate import evaluate

    n = qc["straight_episodes"]
    return {"ss_on_ss": _brief(evaluate(pretrained.PREFIX + SS, episodes=n, seed=77)),
            "ss_on_fscs": _brief(evaluate(pretrained.PREFIX + SS, episodes=n, seed=77,
                                          overrides={"system": "fs-cs", "ik_mode": "table"})),
            "transfer_on_fscs": _brief(evaluate(pretrained.PREFIX + TRANSFER, episodes=n, seed=77))
            if shipped(TRANSFER) else None}


def _heldout(out: str, qc: dict) -> Path:
    from skatesim.terrain import generate_terrain_set

    index = Path(out) / "terrains" / "index.json"
    if not index.is_file():  # the full run's held-out set: terrain k depends on (seed, k) only
        generate_terrain_set(index.parent, qc["goal_terrains"], qc["goal_terrain_seed"], amplitude=(0.0, 0.2),
                             friction=(0.5, 1.0), mesh_format="obj")
    return index


def task_goal_policy(out: str, qc: dict, backend: str, policy: str = GOAL) -> dict:
    """A shipped goal policy (stochastic, seed 0, as the full run's part 3) on held-out terrains:
    all of them for the MuJoCo policy in MuJoCo, the first ``engine_terrains`` for the
    cross-engine matrix's other cells (PyBullet steps a terrain about 5x slower)."""
    from skatesim.train.evaluation.evaluate import evaluate

    n = qc["goal_terrains"] if (backend, policy) == ("mujoco", GOAL) else qc["engine_terrains"]
    r = evaluate(pretrained.PREFIX + policy, backend=backend, episodes=n, terrains=_heldout(out, qc),
                 stochastic=True, seed=0)
    return {"successes": r["successes"], "episodes": r["episodes"], "fell_rate": r["fell_rate"],
            "per_episode": r["per_episode"]}


def task_goal_gait(out: str, qc: dict) -> dict:
    """The open-loop gait on the same held-out terrains (MuJoCo)."""
    from skatesim.train.evaluation.evaluate import evaluate_gait
    from skatesim.train.experiments.presets import ReproduceConfig, goal_env_config

    cfg = goal_env_config(ReproduceConfig.preset("full"), "mujoco").replace(seed=0, num_threads=1)
    r = evaluate_gait(cfg, episodes=qc["goal_terrains"], terrains=_heldout(out, qc))
    return {"successes": r["successes"], "episodes": r["episodes"], "fell_rate": r["fell_rate"],
            "per_episode": r["per_episode"]}


def task_amplitude(out: str, qc: dict, backend: str) -> dict:
    """The shipped ss policy on ss and on fs-cs over the amplitude sweep, in ``backend``."""
    from skatesim.train.evaluation.amplitude import amplitude_sweep

    return {"rows": amplitude_sweep(pretrained.PREFIX + SS, qc["amplitudes"], backends=(backend,),
                                    episodes=qc["amplitude_episodes"])}


def _brief(r: dict) -> dict:
    keys = ("mean_return", "mean_length", "mean_forward_speed_mps", "fell_rate")
    out = {k: r[k] for k in keys}
    out["return_std"] = float(np.std([e["return"] for e in r["per_episode"]]))
    out["episodes"] = r["episodes"]
    return out


# the task list: (name, function, extra args, rough cost in seconds on one core for ordering,
# the shipped policies it needs)
def tasks() -> list[tuple[str, object, tuple, float, tuple[str, ...]]]:
    """The quick reproduction's tasks: (name, function, args, expected seconds, shipped policies needed)."""
    return [("ss_live", task_ss_live, (), 240, (SS,)), ("goal_policy_mujoco", task_goal_policy, ("mujoco",), 160, (GOAL,)),
            ("goal_policy_pybullet", task_goal_policy, ("pybullet",), 130, (GOAL,)),
            # the PyBullet-trained policy at home and in MuJoCo: the 2x2 cross-engine matrix
            ("goal_pybullet_policy_pybullet", task_goal_policy, ("pybullet", GOAL_PYBULLET), 130, (GOAL_PYBULLET,)),
            ("goal_pybullet_policy_mujoco", task_goal_policy, ("mujoco", GOAL_PYBULLET), 50, (GOAL_PYBULLET,)),
            ("goal_gait_mujoco", task_goal_gait, (), 120, (GOAL,)),
            ("amplitude_pybullet", task_amplitude, ("pybullet",), 110, (SS,)),
            ("amplitude_mujoco", task_amplitude, ("mujoco",), 45, (SS,)), ("timing", task_timing, (), 40, ()),
            ("straight_pybullet", task_straight, ("pybullet",), 30, (SS,)), ("transfer", task_transfer, (), 20, (SS,)),
            ("straight_mujoco", task_straight, ("mujoco",), 15, (SS,))]


def _run_task(out: str, name: str, fn, args: tuple, qc: dict, parent: int) -> tuple[str, dict, float]:
    """One task in a worker process (one torch thread); its result is saved as it ends."""
    import threading

    import torch

    def watch():  # a killed reproduce must not leave workers running on
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)
    threading.Thread(target=watch, daemon=True).start()
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    res = fn(out, qc, *args)
    wall = time.perf_counter() - t0
    _save(Path(out), name, {"result": res, "wall_s": wall})
    return name, res, wall


def _save(out: Path, name: str, obj: dict) -> None:
    from skatesim.train.runs.rundir import atomic_write_bytes

    d = out / "parts" / "quick"
    d.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(d / f"{name}.json", json.dumps(obj, indent=1).encode())


def run_quick(out, qc: QuickConfig | None = None, report_only: bool = False) -> tuple[dict, dict]:
    """Run (or finish) every quick task; returns (results, seconds per task)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    qc = qc or QuickConfig()
    if not shipped(SS):
        raise FileNotFoundError(f"the quick reproduction needs the shipped policy {SS}, not in {pretrained.ROOT}")
    out = Path(out)
    results, walls, todo = {}, {}, []
    for name, fn, args, _, needs in sorted(tasks(), key=lambda t: -t[3]):
        if not all(map(shipped, needs)):  # the report says the claim was not measured
            continue
        p = out / "parts" / "quick" / f"{name}.json"
        if p.is_file():
            saved = json.loads(p.read_text())
            results[name], walls[name] = saved["result"], saved["wall_s"]
        elif not report_only:
            todo.append((name, fn, args))
    if todo:
        print(f"[reproduce] quick: {len(todo)} tasks on {qc.processes} processes: "
              f"{', '.join(t[0] for t in todo)}", flush=True)
        _heldout(str(out), asdict(qc))  # once, before the workers read it
        with ProcessPoolExecutor(qc.processes, mp_context=mp.get_context("spawn")) as pool:
            futures = [pool.submit(_run_task, str(out), n, fn, args, asdict(qc), os.getpid()) for n, fn, args in todo]
            for f in as_completed(futures):
                name, res, wall = f.result()
                results[name], walls[name] = res, wall
                print(f"[reproduce] quick: {name} done in {wall:.0f} s", flush=True)
    return results, walls
