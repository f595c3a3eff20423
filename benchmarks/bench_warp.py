"""MuJoCo Warp against MuJoCo C: env steps/s, raw rollout steps/s and PPO steps/s, in one run.

    python benchmarks/bench_warp.py [--device cuda:0] [--sizes 512,1024,4096,8192]
        [--mujoco-sizes 512,1024] [--steps 30] [--ppo-envs 4096] [--out results.json]

For each system (ss, fs-cs with the IK table, fs-js) and size N:
- ``env``: SkateBatchEnv control steps/s x N under random actions (everything: actions,
  IK, backend, task, observations, resets), on ``--backend warp`` and on MujocoBatch
  (MuJoCo C on this machine's cores through ``mujoco.rollout``);
- ``raw``: the same servo references replayed through the engine alone: on warp the
  captured control-step graph, launched back to back with one synchronise at the end
  (no state read-back); on MuJoCo the rollout of bench_env.py.
Then PPO training steps/s end to end (``skatesim.train.ppo.runner.train`` on warp with
``--ppo-envs`` envs, ``--ppo-steps-per-env`` steps each per update, a few iterations).

Goals on one H100 (issue 15): fs-cs env >= 200,000 env steps/s at 4096 envs and >= 70 %
of its raw rollout; PPO >= 100,000 env steps/s. Ratios are within this run only.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

# run as a script (python benchmarks/bench_warp.py), so its own folder is on sys.path and bench_env imports
from bench_env import env_rate as mujoco_env_rate, raw_rate as mujoco_raw_rate

from skatesim.envs.batch import SkateBatchEnv
from skatesim.envs.config import EnvConfig

CASES = (("ss", "table"), ("fs-cs", "table"), ("fs-js", "table"))


def warp_env_rate(env: SkateBatchEnv, steps: int, seed: int = 0) -> tuple[float, list]:
    """Env steps/s under random actions, and the (start reference, target) pairs the env sent."""
    rng = np.random.default_rng(seed)
    # made in the core's namespace up front (device tensors on the torch core), as a policy's would be
    acts = [env.xp.asarray(rng.integers(-1, 2, size=(env.num_envs, env.num_actions))) for _ in range(steps + 2)]
    env.step(acts[0])  # records the graph
    env.step(acts[1])
    sim, real = env.sim, env.sim.step
    sent = []

    def recording(targets):
        sent.append((sim.references.astype(np.float32), np.asarray(targets, dtype=np.float32)))
        return real(targets)

    sim.step = recording
    t0 = time.perf_counter()
    for a in acts[2:]:
        env.step(a)
    rate = steps * env.num_envs / (time.perf_counter() - t0)
    del sim.step
    return rate, sent


def warp_raw_rate(sim, sent: list) -> float:
    """The recorded references through the captured graph alone, synchronised once."""
    import warp as wp

    with wp.ScopedDevice(sim.device):
        wp.synchronize_device(sim.device)
        t0 = time.perf_counter()
        for ref0, target in sent:
            sim._ref0.assign(ref0)
            sim._target.assign(target)
            wp.capture_launch(sim._graph)
        wp.synchronize_device(sim.device)
    return len(sent) * sim.num_envs / (time.perf_counter() - t0)


def bench_case(backend: str, system: str, ik: str, n: int, steps: int, device: str | None,
               arrays: str | None = None) -> dict:
    from skatesim.arrays import default_arrays

    extra = {"device": device} if backend == "warp" else {}
    t0 = time.perf_counter()
    cfg = EnvConfig(system=system, backend=backend, num_envs=n, ik_mode=ik, **extra)
    # the training path's core: torch on the Warp device, numpy on MuJoCo (--arrays overrides for warp)
    env = SkateBatchEnv(cfg, arrays=(arrays if backend == "warp" and arrays else default_arrays(cfg)))
    build = time.perf_counter() - t0
    try:
        if backend == "warp":
            rate, sent = warp_env_rate(env, steps)
            raw = warp_raw_rate(env.sim, sent)
        else:
            rate, refs, start = mujoco_env_rate(env, steps)
            raw = mujoco_raw_rate(env, refs, start)
    finally:
        env.close()
    return {"backend": backend, "system": system, "ik": ik if system == "fs-cs" else None, "num_envs": n,
            "env_steps_per_s": round(rate), "raw_steps_per_s": round(raw), "env_over_raw": round(rate / raw, 3),
            "physics_steps_per_s": round(raw * EnvConfig().decimation), "build_s": round(build, 1),
            "arrays": env.xp.name}


def ppo_rate(num_envs: int, steps_per_env: int, iterations: int, device: str | None) -> dict:
    """PPO on warp end to end: env steps/s of ``train`` over ``iterations`` updates."""
    from dataclasses import replace

    from skatesim.train.ppo.config import PPOConfig, TrainConfig
    from skatesim.train.ppo.training import train

    env = EnvConfig(backend="warp", device=device, num_envs=num_envs)
    cfg = TrainConfig(env=env, ppo=replace(PPOConfig(), steps_per_update=num_envs * steps_per_env),
                      total_steps=num_envs * steps_per_env * iterations, save_interval=10 ** 6)
    import csv

    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        summary = train(cfg, Path(d) / "run", quiet=True)
        wall = time.perf_counter() - t0
        with open(Path(d) / "run" / "progress.csv") as f:
            it = list(csv.DictReader(f))
    # steady state: from the end of the first update (set-up, graph capture) to the last
    steady = None
    if len(it) > 1:
        steps = float(it[-1]["env_steps"]) - float(it[0]["env_steps"])
        steady = round(steps / (float(it[-1]["wall_clock_s"]) - float(it[0]["wall_clock_s"])))
    return {"num_envs": num_envs, "steps_per_env": steps_per_env, "iterations": iterations,
            "env_steps": summary.env_steps, "wall_s": round(wall, 2),
            "train_steps_per_s_incl_setup": round(summary.env_steps / wall), "train_steps_per_s": steady}


def _sizes(text: str) -> list[int]:
    return [int(v) for v in text.split(",") if v.strip()]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default=None, help="Warp device (default: Warp's preferred one)")
    ap.add_argument("--sizes", type=_sizes, default=[512, 1024, 4096, 8192], help="warp env counts")
    ap.add_argument("--mujoco-sizes", type=_sizes, default=None, help="MuJoCo C env counts (default: --sizes)")
    ap.add_argument("--systems", default="ss,fs-cs,fs-js")
    ap.add_argument("--steps", type=int, default=30, help="timed control steps per case")
    ap.add_argument("--ppo-envs", type=int, default=4096, help="0 skips the PPO measurement")
    ap.add_argument("--ppo-steps-per-env", type=int, default=24)
    ap.add_argument("--ppo-iterations", type=int, default=3)
    ap.add_argument("--arrays", choices=("numpy", "torch"), default=None,
                    help="the warp env core's arrays (default torch, as training: see skatesim/arrays.py)")
    ap.add_argument("--out", help="also write the results here (JSON)")
    args = ap.parse_args()
    systems = args.systems.split(",")
    rows = []
    for backend, sizes in (("warp", args.sizes), ("mujoco", args.mujoco_sizes or args.sizes)):
        for system, ik in CASES:
            if system not in systems:
                continue
            for n in sizes:
                r = bench_case(backend, system, ik, n, args.steps, args.device, args.arrays)
                rows.append(r)
                print(f"{backend:<7}{system:<7}{n:>6} envs  env {r['env_steps_per_s']:>10,}/s  "
                      f"raw {r['raw_steps_per_s']:>10,}/s  env/raw {r['env_over_raw']:5.2f}  "
                      f"(built in {r['build_s']} s)", file=sys.stderr, flush=True)
    result = {"device": args.device, "cases": rows}
    for n in sorted(set(args.sizes) & set(args.mujoco_sizes or args.sizes)):
        for system, _ in CASES:
            w = [r for r in rows if r["backend"] == "warp" and r["system"] == system and r["num_envs"] == n]
            m = [r for r in rows if r["backend"] == "mujoco" and r["system"] == system and r["num_envs"] == n]
            if w and m:
                result.setdefault("warp_over_mujoco_env", {})[f"{system}@{n}"] = round(
                    w[0]["env_steps_per_s"] / m[0]["env_steps_per_s"], 2)
    if args.ppo_envs:
        result["ppo"] = ppo_rate(args.ppo_envs, args.ppo_steps_per_env, args.ppo_iterations, args.device)
        p = result["ppo"]
        print(f"PPO on warp, {args.ppo_envs} envs: {p['train_steps_per_s']} env steps/s after the first update "
              f"({p['train_steps_per_s_incl_setup']} including set-up)",
              file=sys.stderr, flush=True)
    print(json.dumps(result))
    if args.out:
        Path(args.out).write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
