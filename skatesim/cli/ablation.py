"""``skatesim ablation``: train recipes x seeds and evaluate each on the held-out terrains."""
from __future__ import annotations

import argparse

from skatesim.cli.common import command, positive_int


def register(sub) -> argparse.ArgumentParser:
    a = command(sub, "ablation", "train recipes x seeds, evaluate each on the held-out terrains, write "
                "DIR/ablation.md, .json, .png", run)
    a.add_argument("--variants", default="paper,curriculum,randomised,perceptive,robust",
                   help="comma-separated recipes (train/experiments/recipes.py)")
    a.add_argument("--seeds", default="0,1,2", help="comma-separated training seeds")
    a.add_argument("--steps", type=positive_int, default=None,
                   help="env steps per run (default: each recipe's budget, the paper's 2 M unless it names one)")
    a.add_argument("--backends", default="mujoco,pybullet",
                   help="comma-separated engines: runs train in the first, every one evaluates")
    a.add_argument("--terrains", type=positive_int, default=100, help="held-out terrains (one episode each)")
    a.add_argument("--num-envs", type=positive_int, default=64)
    a.add_argument("--episode-length", type=positive_int, default=1000, help="control steps per episode")
    a.add_argument("--jobs", type=positive_int, default=None,
                   help="units at once, one core each (default: one per core; 1: in this process, no Ray)")
    a.add_argument("--address", help="a running Ray cluster (default: RAY_ADDRESS, else Ray started here)")
    a.add_argument("--out", required=True, metavar="DIR")
    return a


def run(args) -> int:
    from skatesim.train.experiments.ablation import ablation, config_from_args

    cfg = config_from_args(args.variants, args.seeds, args.steps, args.backends, args.terrains, args.num_envs,
                           args.episode_length, args.jobs)
    print(ablation(args.out, cfg, address=args.address))
    return 0
