"""``skatesim train``: train a policy with rsl_rl PPO (train/experiments/launch.py decides the
run's config, or what a resume may change)."""
from __future__ import annotations

import argparse
import sys

from skatesim.backends.engines import BACKENDS
from skatesim.cli.common import (
    command,
    positive_int,
    print_json,
    progress_to_stderr,
    success_named,
)
from skatesim.systems import IK_MODES, SYSTEMS
from skatesim.train.experiments.recipes import RECIPES


def register(sub) -> argparse.ArgumentParser:
    t = command(sub, "train", "train a policy with rsl_rl PPO", run)
    t.add_argument("--task", choices=("skate-straight", "skate-to-goal"), default="skate-straight")
    t.add_argument("--system", choices=SYSTEMS, default="ss")
    t.add_argument("--backend", choices=BACKENDS, default="mujoco")
    t.add_argument("--steps", type=positive_int, default=100_000,
                   help="env steps in total (rounded up to whole iterations; with --resume: extend the run to this; with --recipe: the recipe's budget unless given)")
    # the help lists every recipe, not a copy that goes stale
    t.add_argument("--recipe", default=None, help="a recipe file (FILE.yaml; each ablation row's is next to its "
                   "results in docs/results-2026-12-14/) or a shipped recipe (skatesim/recipes/): " + ", ".join(RECIPES))
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--num-envs", type=positive_int, default=64)
    t.add_argument("--ik", choices=IK_MODES, default="table", help="IK mode (fs-cs)")
    t.add_argument("--terrain-amplitude", type=float, default=None, help="m (skate-to-goal default 0.1)")
    t.add_argument("--init-from", metavar="CHECKPOINT", help="start from this policy (transfer, e.g. ss -> fs-cs)")
    t.add_argument("--save-interval", type=positive_int, default=10, help="iterations between checkpoints")
    t.add_argument("--workers", type=positive_int, default=1,
                   help="processes stepping the simulator (PyBullet runs on one core otherwise)")
    t.add_argument("--steps-per-env", type=positive_int, default=None,
                   help="PPO rollout length per env and update (default: the paper's 2048-step batch "
                        "split over the envs, which is 1 step each at 2048+ envs)")
    t.add_argument("--device", default=None, help="Warp device for --backend warp: cuda:0, cpu (PPO follows a CUDA one)")
    t.add_argument("--set", action="append", metavar="SECTION.FIELD=VALUE",
                   help="override any config field, e.g. ppo.learning_rate=3e-4 or env.num_envs=128 "
                        "(sections env, ppo; total_steps, seed, ... without one); repeatable")
    t.add_argument("--config", metavar="CONFIG_YAML",
                   help="start from a run's config.yaml (flags and --set given as well apply on top)")
    t.add_argument("--resume", action="store_true",
                   help="continue the run in --out from its last checkpoint (--steps N extends it)")
    t.add_argument("--quiet", action="store_true", help="no per-iteration progress lines")
    t.add_argument("--out", required=True, metavar="RUN_DIR")
    return t


def run(args) -> int:
    from skatesim.train.experiments.launch import (
        TRAIN_FIELDS,
        TrainRequest,
        prepare_training,
    )
    from skatesim.train.ppo.training import train

    req = TrainRequest(settings={name: getattr(args, name) for name in TRAIN_FIELDS}, given=frozenset(args.given),
                       out=args.out, config=args.config, recipe=args.recipe, overrides=tuple(args.set or ()),
                       resume=args.resume)
    launch = prepare_training(req)
    for line in launch.notes:
        print(f"skatesim train: {line}", file=sys.stderr)
    summary = progress_to_stderr(train, launch.cfg, args.out, resume=launch.resume, quiet=args.quiet)
    print_json(success_named(summary.to_dict()))
    return 0
