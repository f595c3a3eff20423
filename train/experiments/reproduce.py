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

import contextlib
import json
import os
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from skatesim.backends.engines import engine
from skatesim.envs.config import EnvConfig
from skatesim.systems import get_system
from skatesim.train.ppo.config import TrainConfig
from skatesim.train.jobs.units import JobRunner, Unit, unit_resources
from skatesim.train.evaluation.results import GOAL_CONTROLLERS, Record, Results
from skatesim.train.runs.checkpoints import latest_checkpoint
from skatesim.train.runs.rundir import atomic_write_bytes, every, hold_run_dir
from skatesim.train.jobs.training import train_runs
from skatesim.train.evaluation.knobs import METRICS
from skatesim.train.evaluation.sweep import Cell, grid
from skatesim.train.experiments.presets import (HELDOUT_EVAL_SEED, MATRIX_EVAL_SEED, SKATES_TRACE_SEED, SWEEP_EVAL_SEED,
                                               TRANSFER_EVAL_SEED, ReproduceConfig, goal_env_config)
from skatesim.train.experiments.heldout import cells_or_raise, gait_unit, heldout_terrain_set
from skatesim.train.experiments.quick import run_quick
from skatesim.train.report.markdown import write_report
from skatesim.train.report.quick import write_quick_report
from skatesim.openloop import run_openloop
from skatesim.terrain import load_terrain_set
from skatesim.train.evaluation.amplitude import amplitude_sweep
from skatesim.train.evaluation.evaluate import policy_controller, run_episodes
from skatesim.train.ppo.policy import load_policy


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
    print(f"[reproduce] {msg}", file=sys.stderr, flush=True)


def straight_jobs(out: Path, rc: ReproduceConfig) -> tuple[list, list[str], list]:
    """Part 1's runs: their (system, ik, seed, steps), names and (run dir, TrainConfig)."""
    specs = [(s, "table", seed, rc.straight_steps) for s in ("ss", "fs-cs", "fs-js") for seed in rc.seeds]
    specs += [("fs-cs", mode, rc.seeds[0], rc.ik_mode_steps) for mode in ("function", "cache")]
    names, jobs = [], []
    for system, ik, seed, steps in specs:
        name = f"{system}-{ik}_s{seed}" if get_system(system).needs_ik else f"{system}_s{seed}"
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
        runs[name] = {"system": system, "ik": ik if get_system(system).needs_ik else None, "seed": seed,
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
    on_ss, on_fs = (r.metrics for r in cells_or_raise(evals, runner))
    env = EnvConfig(system="fs-cs", ik_mode="table", episode_length=rc.episode_length, **rc.env_kw(rc.train_backend))
    cfg = TrainConfig(env=env, ppo=rc.ppo(rc.train_backend), total_steps=rc.transfer_steps, seed=rc.seeds[0],
                      init_from=str(src), save_interval=25)
    [s] = train_runs([(out / "transfer" / "ss_to_fs-cs", cfg)], runner)
    return {"source": str(src), "ss_policy_on_ss_return": on_ss["mean_return"],
            "ss_policy_on_fscs_return_before_training": on_fs["mean_return"],
            "run_dir": str(out / "transfer" / "ss_to_fs-cs"), "final_mean_return": s["mean_return"]}


def goal_run_dir(out: Path, rc: ReproduceConfig, seed: int) -> Path:
    """Part 3's run of ``seed``: the first of ``goal_seeds`` keeps the plain name parts 4-5 reuse."""
    base = Path(out) / "goal" / f"fs-cs_{rc.train_backend}"
    return base if seed == rc.goal_seeds[0] else base.with_name(f"{base.name}_s{seed}")


def part_goal(out: Path, rc: ReproduceConfig, runner: JobRunner) -> dict:
    """Part 3: fs-cs skate-to-goal trained on terrain once per seed of ``goal_seeds``, then
    each seed's policy (sampled and its mode) and the open-loop gait on the held-out terrains.
    The first seed's figures are the top-level keys; ``other_seeds`` holds the rest, one dict per seed."""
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
    metrics = [r.metrics for r in cells_or_raise(cells, runner, {"heldout": terrains})]
    seeds = [{"seed": seed, "run_dir": str(run), "train_wall_clock_s": s["wall_clock_s"],
              "policy": metrics[2 * i], "policy_deterministic": metrics[2 * i + 1]}
             for i, (seed, run, s) in enumerate(zip(rc.goal_seeds, runs, summaries))]
    head = seeds[0]
    return {"run_dir": head["run_dir"], "train_wall_clock_s": head["train_wall_clock_s"], "terrains": str(index),
            "policy": head["policy"], "policy_deterministic": head["policy_deterministic"], "gait": gait.value,
            "other_seeds": seeds[1:]}


def part_skates(out: Path, rc: ReproduceConfig, straight: dict) -> dict:
    """Part 4: one sampled fs-cs episode's skate offsets beside the gait's (in this process: a trace)."""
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
                            **(workers if engine(backend).wants_worker_processes else {}))
            jobs.append((d, TrainConfig(env=env, ppo=rc.ppo(backend), total_steps=rc.engine_straight_steps,
                                        seed=rc.seeds[0], save_interval=25)))
            policies.append(("straight_ss", backend, d))
        if backend == rc.train_backend:
            policies.append(("goal_fs-cs", backend, Path(goal["run_dir"])))
            continue
        d = out / "engines" / f"goal_fs-cs_{backend}"
        spread = workers if engine(backend).wants_worker_processes else {}
        jobs.append((d, TrainConfig(env=goal_env_config(rc, backend).replace(**spread),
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
    policies = engine_policies(out, rc, straight, goal, runner)
    cells = engine_cells(rc, policies, goal)
    _say(f"engines: {len(cells)} evaluation cells")
    records = cells_or_raise(cells, runner, {"heldout": load_terrain_set(goal["terrains"])},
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
    os.environ.setdefault("RAY_DEDUP_LOGS", "0")  # Ray would fold units' lines that differ in numbers only
    # progress (the runs' lines, Ray's worker output) on stderr: stdout is the report's path alone
    with hold_run_dir(out, "reproduction directory"), contextlib.redirect_stdout(sys.stderr):
        _keep_config(out, rc)
        runner = JobRunner.for_jobs(rc.jobs, address)
        if rc.quick is not None:  # the quick preset: live ss training and the shipped policies evaluated now
            with runner:
                run_quick(out, rc, runner, report_only=report_only)
            path = write_quick_report(out)
        else:
            path = _reproduce_held(out, rc, report_only, runner)
    _say(f"report written: {path}")
    return path


def _keep_config(out: Path, rc: ReproduceConfig) -> None:
    """Write ``reproduce_config.json``; a directory holding another preset's reproduction is refused."""
    prev = out / "reproduce_config.json"
    if prev.is_file() and json.loads(prev.read_text())["name"] != rc.name:
        raise ValueError(f"'{out}' holds a '{json.loads(prev.read_text())['name']}' reproduction; "
                         f"use another --out for '{rc.name}'")
    atomic_write_bytes(prev, json.dumps(asdict(rc), indent=1).encode())


def _reproduce_held(out: Path, rc: ReproduceConfig, report_only: bool, runner: JobRunner) -> Path:
    timings = _done(out, "timings") or {}
    results = {}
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
    return write_report(out)
