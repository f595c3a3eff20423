"""Skate to goal: does training on the evaluation's amplitude range lift held-out success?

    python benchmarks/goal_training_range.py [--steps 2000000] [--amplitude 0 0.2]
        [--terrains DIR/goal/terrains] [--baseline DIR/goal/fs-cs_mujoco] [--out runs/goal_range]

``skatesim reproduce`` part 3 trains fs-cs skate-to-goal on the paper's terrain
(amplitude 0.1 m) and evaluates on 100 held-out terrains of amplitude [0, 0.2] m,
so half of them are steeper than anything seen in training. This script trains
the same policy (same PPO settings, steps and seed) but with the amplitude drawn
per episode from ``--amplitude``, then evaluates it on the same held-out set
(stochastic, as the paper, and deterministic). With ``--baseline`` it evaluates
that run too, so both counts come from one script on one terrain set. Prints
successes overall and per amplitude quartile; writes result.json in ``--out``.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def by_amplitude(result: dict, amplitudes: np.ndarray, edges: np.ndarray) -> list[str]:
    from skatesim.train.report.evidence import successes_by_bin

    return [f"{k}/{n}" for k, n in successes_by_bin(result["per_episode"], amplitudes, edges)]


def main() -> None:
    from skatesim.terrain import load_terrain_set
    from skatesim.train.ppo.config import TrainConfig
    from skatesim.train.evaluation.evaluate import evaluate
    from skatesim.train.experiments.reproduce import ReproduceConfig, goal_env_config, heldout_terrain_set
    from skatesim.train.ppo.training import train
    from skatesim.train.runs.checkpoints import latest_checkpoint

    rc = ReproduceConfig()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=rc.goal_steps)
    ap.add_argument("--amplitude", type=float, nargs=2, default=(0.0, 0.2), metavar=("LOW", "HIGH"),
                    help="training amplitude range (m), drawn per episode")
    ap.add_argument("--terrains", default=None,
                    help="held-out terrain set (reproduce's DIR/goal/terrains); made with reproduce's seed if absent")
    ap.add_argument("--baseline", default=None, help="a run trained on the paper's fixed 0.1 m, to evaluate beside")
    ap.add_argument("--episodes", type=int, default=rc.goal_terrains)
    ap.add_argument("--out", default="runs/goal_range")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    out = Path(args.out)
    lo, hi = args.amplitude
    env = goal_env_config(rc, "mujoco").replace(terrain_amplitude=max(hi, 1e-6), terrain_amplitude_range=(lo, hi))
    run = out / "fs-cs_mujoco"
    print(f"training fs-cs skate-to-goal, amplitude [{lo}, {hi}] m per episode, {args.steps:,} steps", flush=True)
    t0 = time.perf_counter()
    summary = train(TrainConfig(env=env, total_steps=args.steps, seed=args.seed, save_interval=25), run,
                    resume=latest_checkpoint(run) is not None, label="goal-range")
    train_s = time.perf_counter() - t0

    index = heldout_terrain_set(Path(args.terrains) if args.terrains else out / "terrains", rc)
    amps = np.array([t.amplitude for t in load_terrain_set(index)[:args.episodes]])
    edges = np.linspace(0.0, 0.2, 5)
    result = {"train_amplitude_range": [lo, hi], "steps": summary.env_steps,
              "train_wall_clock_s": round(summary.wall_clock_s, 1), "terrains": str(index),
              "episodes": args.episodes, "amplitude_quartile_edges": edges.tolist(), "policies": {}}
    policies = {"range": run} | ({"baseline": Path(args.baseline)} if args.baseline else {})
    for name, path in policies.items():
        for mode, stochastic in (("stochastic", True), ("deterministic", False)):
            t1 = time.perf_counter()
            r = evaluate(path, episodes=args.episodes, terrains=index, stochastic=stochastic, seed=0)
            row = {"successes": r["successes"], "by_amplitude_quartile": by_amplitude(r, amps, edges),
                   "eval_s": round(time.perf_counter() - t1, 1)}
            result["policies"][f"{name}_{mode}"] = row
            print(f"{name:8s} {mode:13s} successes {row['successes']}/{args.episodes}  "
                  f"by amplitude quartile {' '.join(row['by_amplitude_quartile'])}", flush=True)
    out.mkdir(parents=True, exist_ok=True)
    (out / "result.json").write_text(json.dumps(result, indent=1))
    print(f"training {train_s:.0f} s this session; result in {out / 'result.json'}")


if __name__ == "__main__":
    main()
