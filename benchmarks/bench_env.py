"""Env steps per second for N environments on each system and backend, beside
a raw batched physics rollout of the same model and decimation, in one run.

    python benchmarks/bench_env.py [--envs 64] [--steps 100] [--backends mujoco pybullet]

Goals (issue 5): ss and fs-js env at >= 70 % of the raw rate; fs-cs with live IK
at most 1.3x the cost of fs-js, with the IK table at most 1.05x.
Raw rollout: the env run's own servo references, recorded, replayed from the
same initial state by MuJoCo's ``rollout`` on the batch's models (same motion,
so the same contact work; no actions, IK, observation or task); on PyBullet
the backend's ``step_references`` with the recorded references (PD torques are part of
its physics step).
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from skatesim.envs.batch import SkateBatchEnv
from skatesim.envs.config import EnvConfig


def env_rate(env: SkateBatchEnv, steps: int, seed: int = 0) -> tuple[float, list, object]:
    """Env steps/s under random actions; also the servo references it sent and its start state."""
    rng = np.random.default_rng(seed)
    acts = [rng.integers(-1, 2, size=(env.num_envs, env.num_actions)) for _ in range(steps + 1)]
    env.step(acts[0])
    sim = env.sim
    start = sim._state.copy() if env.cfg.backend == "mujoco" else None
    recorded = []
    t0 = time.perf_counter()
    for a in acts[1:]:
        env.step(a)
        recorded.append(sim.last_references)
    rate = steps * env.num_envs / (time.perf_counter() - t0)
    return rate, recorded, start


def raw_rate(env: SkateBatchEnv, refs: list, start) -> float:
    sim = env.sim
    t0 = time.perf_counter()
    if env.cfg.backend == "mujoco":
        state = start
        for r in refs:
            out, _ = sim._pool.rollout(sim.models, sim.datas, state, r)
            state = out[:, -1]
    else:
        for r in refs:
            sim.step_references(r)
    return len(refs) * env.num_envs / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--backends", nargs="+", default=["mujoco", "pybullet"])
    args = ap.parse_args()
    cases = [("ss", None), ("ss-derived", None), ("fs-js", None), ("fs-cs", "function"), ("fs-cs", "table"), ("fs-cs", "cache")]
    rows = []
    for backend in args.backends:
        steps = args.steps if backend == "mujoco" else max(10, args.steps // 4)
        for system, ik in cases:
            cfg = EnvConfig(system=system, backend=backend, num_envs=args.envs, ik_mode=ik or "table")
            env = SkateBatchEnv(cfg)
            rate, refs, start = env_rate(env, steps)
            raw = raw_rate(env, refs, start)
            rows.append({"backend": backend, "system": system, "ik": ik, "env_steps_per_s": round(rate),
                         "raw_steps_per_s": round(raw), "env_over_raw": round(rate / raw, 3)})
            env.close()
            print(f"{backend:<9}{system:<11}{ik or '':<9} env {rate:>9,.0f}/s  raw {raw:>9,.0f}/s  "
                  f"env/raw {rate / raw:5.2f}", flush=True)
    for backend in args.backends:
        by = {(r["system"], r["ik"]): r["env_steps_per_s"] for r in rows if r["backend"] == backend}
        js = by[("fs-js", None)]
        for mode in ("function", "table", "cache"):
            print(f"{backend}: fs-cs ({mode}) costs {js / by[('fs-cs', mode)]:.2f}x fs-js per step")
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
