"""Gymnasium vector env steps/s: the batched vector entry point against
SyncVectorEnv of the same number of single envs, side by side in one run.

    python benchmarks/bench_vector_env.py [--envs 64] [--steps 200] [--id skatesim/SkateStraight-SS-v0]
                                          [--backend mujoco] [--workers 1] [--json]

The batched env (``make_vec(..., vectorization_mode="vector_entry_point")``)
steps all N environments in one ``mujoco.rollout`` call (PyBullet: over
``--workers`` processes); ``SyncVectorEnv`` steps N ``SkateEnv`` one after
another. Both get the same random actions. Goal (issue 12): >= 5x at N = 64.
"""
from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np

import skatesim

gym.register_envs(skatesim)


def vector_rate(env_id: str, mode: str, num_envs: int, steps: int, **kwargs) -> float:
    """Env steps per second (num_envs x steps / wall-clock) of one vectorization mode."""
    env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode=mode, **kwargs)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = [rng.integers(0, 3, size=env.action_space.shape) for _ in range(steps + 5)]
    for a in actions[:5]:  # warm-up: first rollout call, caches
        env.step(a)
    t0 = time.perf_counter()
    for a in actions[5:]:
        env.step(a)
    elapsed = time.perf_counter() - t0
    env.close()
    return num_envs * steps / elapsed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--id", default="skatesim/SkateStraight-SS-v0")
    ap.add_argument("--backend", default="mujoco", choices=("mujoco", "pybullet"))
    ap.add_argument("--workers", type=int, default=1, help="PyBullet worker processes of the batched env")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    batched = vector_rate(args.id, "vector_entry_point", args.envs, args.steps, backend=args.backend,
                          num_workers=args.workers)
    sync = vector_rate(args.id, "sync", args.envs, args.steps, backend=args.backend)
    res = {"id": args.id, "backend": args.backend, "num_envs": args.envs, "steps": args.steps,
           "vector_entry_point_steps_per_s": round(batched, 1), "sync_steps_per_s": round(sync, 1),
           "speedup": round(batched / sync, 2)}
    if args.json:
        print(json.dumps(res))
    else:
        print(f"{args.id} on {args.backend}, N = {args.envs}, {args.steps} steps each")
        print(f"  vector_entry_point: {batched:10,.0f} env steps/s")
        print(f"  SyncVectorEnv:      {sync:10,.0f} env steps/s")
        print(f"  speed-up:           {batched / sync:10.2f}x  (goal >= 5x)")


if __name__ == "__main__":
    main()
