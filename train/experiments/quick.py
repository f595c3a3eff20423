"""`skatesim reproduce --quick`: what a laptop shows in minutes, and claims that hold.

The quick preset of ``reproduce``: its tasks are units on the same job runner (Ray, or in
process with ``--jobs 1``), their rows are :class:`Record` s in the same ``results.json``,
and ``report/claims.py``'s one table judges them. Three kinds of numbers, and every
claims row says which it rests on:

- trained now: ss skate-straight trained live with the shipped run's config, two seeds at
  once (one per core), each until its deterministic policy skates the criterion's speed on
  flat ground or the step cap runs out; training throughput of each system, timed now;
- shipped policy, evaluated now: the full run's final policies (``skatesim/pretrained``)
  evaluated with today's code in both engines (a claim whose policy this build does not
  ship is reported as not measured): skate to goal on the full run's 100 held-out terrains
  against the open-loop gait, the goal policies trained in MuJoCo and in PyBullet each in
  both engines (the 2x2 cross-engine matrix), the transfer row, the amplitude sweep;
- curve from the full run: the shipped progress.csv files.

The driver writes ``parts/quick/<task>.json`` (a task's records and wall-clock) as each
unit ends, and it is not recomputed when the command is run again; a live seed killed part
way resumes its run from the last checkpoint. On a cluster (``--address``) a live seed's run
directory stays on the node that trained it; its records carry every number the report uses.
"""
from __future__ import annotations

import contextlib
import json
import shutil
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np

from skatesim import pretrained
from skatesim.envs.config import EnvConfig
from skatesim.progress import format_eta
from skatesim.train.evaluation.amplitude import amplitude_sweep
from skatesim.train.evaluation.evaluate import evaluate, evaluate_gait
from skatesim.train.evaluation.results import Record, Results
from skatesim.train.experiments.presets import HELDOUT_EVAL_SEED, QuickConfig, ReproduceConfig, goal_env_config
from skatesim.train.jobs.units import JobRunner, Unit
from skatesim.train.ppo.config import TrainConfig
from skatesim.train.ppo.config_io import write_config
from skatesim.train.ppo.training import train
from skatesim.train.report.sources import (FSCS, FSJS, GOAL, GOAL_PYBULLET, SHIPPED, SS, TRAINED_NOW,  # noqa: F401
                                           TRANSFER, read_curve, shipped)
from skatesim.train.runs.checkpoints import checkpoint_meta, latest_checkpoint, load_checkpoint
from skatesim.train.runs.rundir import atomic_write_bytes
from skatesim.terrain import generate_terrain_set, load_terrain_set, read_index

GAIT = "open-loop gait"


@dataclass(frozen=True)
class QuickTask:
    """One unit of the quick reproduction: ``fn(out, qc, *args)`` gives its records."""

    name: str
    fn: Callable[..., list[Record]]
    args: tuple = ()
    cost_s: float = 1.0  # rough seconds on one core: the runner starts the costliest first
    needs: tuple[str, ...] = ()  # shipped policies it evaluates (absent: the claim is not measured)


# ---- the live row: ss trained until it skates ----

def live_config(qc: QuickConfig, seed: int) -> TrainConfig:
    """The shipped ss run's config and ``seed``, one thread, checkpoints at every speed check
    (the test sizes override its env count, episode length and batch)."""
    full = TrainConfig.from_dict(pretrained.manifest(SS)["training_config"])
    env = full.env.replace(num_threads=1, **{k: val for k, val in (("num_envs", qc.live_num_envs),
                                                                   ("episode_length", qc.live_episode_length))
                                             if val is not None})
    ppo = full.ppo if qc.live_steps_per_update is None else replace(full.ppo, steps_per_update=qc.live_steps_per_update)
    return TrainConfig(env=env, ppo=ppo, total_steps=qc.live_cap_steps, seed=seed,
                       save_interval=qc.live_check_iterations, torch_threads=1)


def _speed(r: dict) -> dict:
    s = [e["forward_speed_mps"] for e in r["per_episode"]]
    return {"speed": float(np.mean(s)), "speed_std": float(np.std(s)), "episodes": len(s)}


def _check(run: Path, qc: QuickConfig) -> dict:
    """The run's newest checkpoint: its iteration, steps, training wall-clock and deterministic speed."""
    ck = latest_checkpoint(run)
    meta = checkpoint_meta(load_checkpoint(ck))
    r = evaluate(ck, episodes=qc.speed_episodes, seed=0)
    return {"iteration": meta.iteration, "env_steps": meta.env_steps, "wall_clock_s": meta.wall_clock_s,
            "return": r["mean_return"], **_speed(r)}


def train_to_target(run: Path, cfg: TrainConfig, qc: QuickConfig, label: str) -> list[dict]:
    """Train ``cfg`` in ``run`` in steps of ``live_check_iterations`` (each an extension of the
    same run: config.yaml's length grows, the run resumes), checking the speed after each,
    until it reaches ``live_target_speed`` or the cap; the checks are kept in ``run/checks.json``."""
    per_it = cfg.steps_per_iteration
    cap_its = max(1, -(-qc.live_cap_steps // per_it))
    store = run / "checks.json"
    checks = json.loads(store.read_text()) if store.is_file() else []
    while not checks or (checks[-1]["speed"] < qc.live_target_speed and checks[-1]["iteration"] + 1 < cap_its):
        done = checks[-1]["iteration"] + 1 if checks else 0
        step = replace(cfg, total_steps=min(done + qc.live_check_iterations, cap_its) * per_it)
        if (run / "config.yaml").is_file():
            write_config(step, run / "config.yaml")  # the run's config says how long it now is
            train(None, run, resume=True, quiet=True, label=label)
        else:
            train(step, run, quiet=True, label=label)
        checks.append(_check(run, qc))
        atomic_write_bytes(store, json.dumps(checks, indent=1).encode())
        c = checks[-1]
        print(f"[{label}] {c['env_steps']:,} steps ({c['wall_clock_s'] / 60:.1f} min of training): "
              f"{c['speed']:.2f} m/s, target {qc.live_target_speed:g}", file=sys.stderr, flush=True)
    return checks


def task_ss_live(out: str, qc: QuickConfig, seed: int) -> list[Record]:
    """One live ss seed trained to the criterion (or the cap): its checks, its curve, and whether it met it."""
    run = Path(out) / "ss_live" / f"s{seed}"
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(sys.stderr):  # stdout is the command's result alone
        checks = train_to_target(run, live_config(qc, seed), qc, f"quick ss s{seed}")
    hit = next((c for c in checks if c["speed"] >= qc.live_target_speed), None)
    return [Record("live", "ss", "mujoco", "mujoco", "seed", seed, metrics={
        "run_dir": str(run), "target_speed": qc.live_target_speed, "cap_steps": qc.live_cap_steps,
        "met": hit is not None, "steps_to_target": hit and hit["env_steps"],
        "wall_clock_to_target_s": hit and hit["wall_clock_s"], "checks": checks,
        "session_s": time.perf_counter() - t0, "curve": read_curve(run / "progress.csv")})]


def task_live_gait(out: str, qc: QuickConfig) -> list[Record]:
    """The open-loop gait's speed on the live runs' flat ground (their env, seed 0)."""
    env = live_config(qc, 0).env.replace(seed=0)
    return [Record("live_gait", GAIT, None, "mujoco", metrics=_speed(evaluate_gait(env, episodes=qc.speed_episodes)))]


# ---- the shipped policies, evaluated now; throughput timed now ----

def task_timing(out: str, qc: QuickConfig) -> list[Record]:
    """Training env steps/s of each system (and fs-cs with live IK), timed now, one after another."""
    recs = []
    for label, system, ik in (("ss", "ss", "table"), ("fs-cs (table)", "fs-cs", "table"), ("fs-js", "fs-js", "table"),
                              ("fs-cs (function)", "fs-cs", "function")):
        env = EnvConfig(system=system, ik_mode=ik, num_envs=64, num_threads=1)
        cfg = TrainConfig(env=env, total_steps=qc.timing_iterations * 2048, save_interval=1000)
        d = Path(out) / "timing" / label.replace(" ", "").replace("(", "-").replace(")", "")
        shutil.rmtree(d, ignore_errors=True)
        train(cfg, d, quiet=True)
        c = read_curve(d / "progress.csv")  # per iteration after the first: no start-up in the rates
        rates = (np.diff(c["env_steps"]) / np.diff(c["wall_clock_s"])).tolist()
        recs.append(Record("timing", label, "mujoco", "mujoco", metrics={"steps_per_s_per_iteration": rates,
                                                                        "iterations": qc.timing_iterations}))
    return recs


def _brief(r: dict) -> dict:
    out = {k: r[k] for k in ("mean_return", "mean_length", "mean_forward_speed_mps", "fell_rate", "episodes")}
    out["return_std"] = float(np.std([e["return"] for e in r["per_episode"]]))
    return out


def task_straight(out: str, qc: QuickConfig, backend: str) -> list[Record]:
    """The three shipped skate-straight policies, deterministic, in ``backend``."""
    return [Record("shipped_straight", name, "mujoco", backend,
                   metrics=_brief(evaluate(pretrained.PREFIX + name, backend=backend, episodes=qc.straight_episodes,
                                           seed=11))) for name in filter(shipped, (SS, FSCS, FSJS))]


def task_transfer(out: str, qc: QuickConfig) -> list[Record]:
    """The transfer row: the shipped ss policy on ss and on fs-cs (zero-shot), the shipped
    transfer policy on fs-cs; deterministic, MuJoCo, as part 2 of the full run."""
    n, fscs = qc.straight_episodes, {"system": "fs-cs", "ik_mode": "table"}
    runs = [(SS, "ss", None), (SS, "fs-cs", fscs)] + ([(TRANSFER, "fs-cs", None)] if shipped(TRANSFER) else [])
    return [Record("shipped_transfer", name, "mujoco", "mujoco", metrics={
        "system": system, **_brief(evaluate(pretrained.PREFIX + name, episodes=n, seed=77, overrides=over))})
        for name, system, over in runs]


def _goal_metrics(r: dict) -> dict:
    return {k: r[k] for k in ("successes", "episodes", "fell_rate", "per_episode")}


def task_goal_policy(out: str, qc: QuickConfig, terrains, backend: str, policy: str = GOAL) -> list[Record]:
    """A shipped goal policy (stochastic, seed 0, as the full run's part 3) on held-out terrains:
    all of them for the MuJoCo policy in MuJoCo, the first ``engine_terrains`` for the
    cross-engine matrix's other cells (PyBullet steps a terrain about 5x slower)."""
    trained = "pybullet" if policy == GOAL_PYBULLET else "mujoco"
    n = qc.goal_terrains if (backend, policy) == (trained, GOAL) else qc.engine_terrains  # GOAL at home: all
    r = evaluate(pretrained.PREFIX + policy, backend=backend, episodes=n, terrains=terrains, stochastic=True,
                 seed=HELDOUT_EVAL_SEED)
    return [Record("shipped_goal", policy, trained, backend, metrics=_goal_metrics(r))]


def task_goal_gait(out: str, qc: QuickConfig, terrains) -> list[Record]:
    """The open-loop gait on the same held-out terrains (MuJoCo)."""
    cfg = goal_env_config(ReproduceConfig.preset("full"), "mujoco").replace(seed=HELDOUT_EVAL_SEED, num_threads=1)
    r = evaluate_gait(cfg, episodes=qc.goal_terrains, terrains=terrains)
    return [Record("shipped_goal", GAIT, None, "mujoco", metrics=_goal_metrics(r))]


def task_amplitude(out: str, qc: QuickConfig, backend: str) -> list[Record]:
    """The shipped ss policy on ss and on fs-cs over the amplitude sweep, in ``backend``."""
    rows = amplitude_sweep(pretrained.PREFIX + SS, qc.amplitudes, backends=(backend,), episodes=qc.amplitude_episodes)
    return [Record("amplitude", SS, "mujoco", r["backend"], "amplitude", r["amplitude"], metrics=r) for r in rows]


def tasks(qc: QuickConfig) -> list[QuickTask]:
    """The quick reproduction's tasks (``terrains``: the held-out set, passed in by the driver)."""
    live = [QuickTask(f"ss_live_s{seed}", task_ss_live, (seed,), 300, (SS,)) for seed in qc.live_seeds]
    return live + [
        QuickTask("live_gait", task_live_gait, (), 5, (SS,)),
        QuickTask("goal_policy_mujoco", task_goal_policy, ("terrains", "mujoco"), 160, (GOAL,)),
        QuickTask("goal_policy_pybullet", task_goal_policy, ("terrains", "pybullet"), 130, (GOAL,)),
        # the PyBullet-trained policy at home and in MuJoCo: the 2x2 cross-engine matrix
        QuickTask("goal_pybullet_policy_pybullet", task_goal_policy, ("terrains", "pybullet", GOAL_PYBULLET), 130,
                  (GOAL_PYBULLET,)),
        QuickTask("goal_pybullet_policy_mujoco", task_goal_policy, ("terrains", "mujoco", GOAL_PYBULLET), 50,
                  (GOAL_PYBULLET,)),
        QuickTask("goal_gait_mujoco", task_goal_gait, ("terrains",), 120, (GOAL,)),
        QuickTask("amplitude_pybullet", task_amplitude, ("pybullet",), 110, (SS,)),
        QuickTask("amplitude_mujoco", task_amplitude, ("mujoco",), 45, (SS,)),
        QuickTask("timing", task_timing, (), 40, ()),
        QuickTask("straight_pybullet", task_straight, ("pybullet",), 30, (SS,)),
        QuickTask("transfer", task_transfer, (), 20, (SS,)),
        QuickTask("straight_mujoco", task_straight, ("mujoco",), 15, (SS,))]


def run_task(fn, out: str, qc: QuickConfig, *args) -> dict:
    """One task as a unit (one torch thread): its records as plain data and its wall-clock."""
    import torch

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    records = fn(out, qc, *args)
    return {"records": [r.to_dict() for r in records], "wall_s": time.perf_counter() - t0}


def _heldout(out: Path, qc: QuickConfig) -> list:
    """The full run's held-out set (terrain k depends on (seed, k) only), made once in ``out/terrains``."""
    index = out / "terrains" / "index.json"
    if not index.is_file() or not read_index(index).get("complete", True):
        generate_terrain_set(index.parent, qc.goal_terrains, qc.goal_terrain_seed, amplitude=(0.0, 0.2),
                             friction=(0.5, 1.0))
    return load_terrain_set(index)


def _say(msg: str) -> None:
    print(f"[reproduce] quick: {msg}", file=sys.stderr, flush=True)


def run_quick(out, rc: ReproduceConfig, runner: JobRunner, report_only: bool = False) -> Results:
    """Run (or finish) every quick task of ``rc.quick`` on ``runner`` and write ``out/results.json``."""
    qc = rc.quick or QuickConfig()
    if not shipped(SS):
        raise FileNotFoundError(f"the quick reproduction needs the shipped policy {SS}, not in {pretrained.ROOT}")
    out, parts = Path(out), Path(out) / "parts" / "quick"
    saved, todo = {}, []
    for t in tasks(qc):
        if not all(map(shipped, t.needs)):  # the report says the claim was not measured
            continue
        p = parts / f"{t.name}.json"
        kept = json.loads(p.read_text()) if p.is_file() else {}
        if "records" in kept:  # a part written before typed records is run again
            saved[t.name] = kept
        elif not report_only:
            todo.append(t)
    if todo:
        _say(f"{len(todo)} tasks on {'this process' if runner.in_process else f'{rc.processes} cores'}: "
             f"{', '.join(t.name for t in todo)}")
        terrains = runner.put(_heldout(out, qc)) if any("terrains" in t.args for t in todo) else None
        units = [Unit(t.name, run_task, (t.fn, str(out), qc, *(terrains if a == "terrains" else a for a in t.args)),
                      cost=t.cost_s) for t in todo]

        def arrived(i, outcome):  # the driver writes every result file, as each unit ends
            parts.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(parts / f"{todo[i].name}.json", json.dumps(outcome.value, indent=1).encode())
            saved[todo[i].name] = outcome.value
        runner.run(units, on_result=arrived,
                   progress=lambda done, eta: f"quick: tasks {done}/{len(units)}, ETA {format_eta(eta)}")
    order = [t.name for t in tasks(qc) if t.name in saved]
    records = tuple(Record.from_dict(r) for name in order for r in saved[name]["records"])
    results = Results(asdict(rc), {name: saved[name]["wall_s"] for name in order}, records)
    results.save(out)
    return results
