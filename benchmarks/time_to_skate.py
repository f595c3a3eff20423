"""Time to skate: ss skate-straight on MuJoCo, trained with skatesim's rsl_rl PPO,
until its deterministic policy skates at least as fast as the open-loop gait.

    python benchmarks/time_to_skate.py [--steps 1000000] [--out runs/time_to_skate]
    python benchmarks/time_to_skate.py --evaluate-only --out RUN_DIR   # a run trained elsewhere
                                                                       # (e.g. skatesim train --backend warp)

Trains once (checkpoints every ``--every`` iterations), then evaluates each
checkpoint's deterministic policy on flat ground (8 episodes of 1000 steps) and
reads its training wall-clock from the checkpoint. Prints the env steps and
seconds at which the policy first matched the open-loop gait's speed, the
training throughput, and where the time goes (physics, policy, learning);
writes curve.csv and curve.png in the run directory.
"""
from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

import numpy as np


def main() -> None:
    from skatesim.envs.config import EnvConfig
    from skatesim.openloop import run_openloop
    from skatesim.train.ppo.config import TrainConfig
    from skatesim.train.evaluation.evaluate import evaluate
    from skatesim.train.ppo.training import train
    from skatesim.train.runs.checkpoints import checkpoint_meta, load_checkpoint

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--every", type=int, default=25, help="iterations between checkpoints")
    ap.add_argument("--out", default="runs/time_to_skate")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--evaluate-only", action="store_true",
                    help="only evaluate the checkpoints already in --out (on MuJoCo C)")
    args = ap.parse_args()
    out = Path(args.out)
    gait = run_openloop("ss", "mujoco", 1000)
    print(f"open-loop gait: {gait.mean_speed_mps:.3f} m/s on flat ground")
    if args.evaluate_only:
        last = checkpoint_meta(load_checkpoint(sorted((out / "checkpoints").glob("model_*.pt"),
                                                      key=lambda p: int(p.stem.split("_")[1]))[-1]))
        env_steps, wall_clock_s = last.env_steps, last.wall_clock_s
    else:
        cfg = TrainConfig(env=EnvConfig(), total_steps=args.steps, save_interval=args.every, seed=args.seed)
        summary = train(cfg, out, resume=(out / "checkpoints" / "latest.json").is_file())
        env_steps, wall_clock_s = summary.env_steps, summary.wall_clock_s
    rows = []
    for ck in sorted((out / "checkpoints").glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[1])):
        meta = checkpoint_meta(load_checkpoint(ck))
        ev = evaluate(ck, episodes=8, seed=123)
        rows.append({"iteration": meta.iteration, "env_steps": meta.env_steps,
                     "wall_clock_s": round(meta.wall_clock_s, 1),
                     "deterministic_speed_mps": round(ev["mean_forward_speed_mps"], 4)})
        print(json.dumps(rows[-1]), flush=True)
    with open(out / "curve.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    hit = next((r for r in rows if r["deterministic_speed_mps"] >= gait.mean_speed_mps), None)
    _plot(rows, gait.mean_speed_mps, out / "curve.png")
    steps_per_s = env_steps / max(wall_clock_s, 1e-9)
    result = {"open_loop_speed_mps": round(gait.mean_speed_mps, 3), "train_steps_per_s": round(steps_per_s),
              "total_env_steps": env_steps, "train_wall_clock_s": wall_clock_s,
              "reached": hit is not None, "reached_at_env_steps": hit and hit["env_steps"],
              "reached_at_wall_clock_s": hit and hit["wall_clock_s"],
              "best_deterministic_speed_mps": max(r["deterministic_speed_mps"] for r in rows),
              "time_split": None if args.evaluate_only else _time_split()}
    print(json.dumps(result))


def _time_split(n: int = 64, steps: int = 100) -> dict:
    """Where one iteration's time goes: physics, the rest of the env, policy inference, PPO update."""
    import torch
    from tensordict import TensorDict

    from skatesim.envs.config import EnvConfig
    from skatesim.envs.vec_env import SkateVecEnv
    from skatesim.train.ppo.config import TrainConfig
    from skatesim.train.ppo.runner import SkateRunner

    cfg = TrainConfig(env=EnvConfig(num_envs=n))
    env = SkateVecEnv(cfg.env)
    runner = SkateRunner(env, cfg, None)
    policy = runner.alg.get_policy()
    obs = env.get_observations()
    t_policy = t_env = 0.0
    sim = env.core.sim
    phys0 = sim.physics_seconds
    for _ in range(steps):
        t = time.perf_counter()
        with torch.inference_mode():
            a = policy(obs, stochastic_output=True)
        t_policy += time.perf_counter() - t
        t = time.perf_counter()
        obs, *_ = env.step(a)
        t_env += time.perf_counter() - t
    physics = sim.physics_seconds - phys0  # before learn() steps the env again
    t = time.perf_counter()
    runner.learn(1)
    t_learn = time.perf_counter() - t
    per_step = 1.0 / (steps * n)
    return {"physics_s_per_env_step": physics * per_step, "env_other_s_per_env_step": (t_env - physics) * per_step,
            "policy_s_per_env_step": t_policy * per_step,
            "one_iteration_incl_update_s": t_learn, "env_steps_per_iteration": cfg.steps_per_iteration}


def _plot(rows, gait_speed, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    x = [r["env_steps"] for r in rows]
    w = [r["wall_clock_s"] for r in rows]
    v = [r["deterministic_speed_mps"] for r in rows]
    for a, xs, label in ((ax[0], x, "env steps"), (ax[1], w, "wall-clock (s)")):
        a.plot(xs, v, "o-", label="rsl_rl PPO, deterministic policy")
        a.axhline(gait_speed, color="k", ls="--", label="open-loop gait")
        a.set_xlabel(label)
        a.set_ylabel("forward speed (m/s)")
    ax[0].legend()
    fig.suptitle("ss skate-straight on MuJoCo: time to skate")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
