"""``skatesim sweep``: evaluate checkpoints x engines x knob values on Ray (or in this process with
``--jobs 1``): CSV, JSON, heat map."""
from __future__ import annotations

import argparse

from skatesim.backends.engines import BACKENDS
from skatesim.cli.common import positive_int


def register(sub) -> argparse.ArgumentParser:
    w = sub.add_parser("sweep", help="evaluate checkpoints x engines x knob values on Ray: CSV, JSON, heat map",
                       description="Evaluate checkpoints x engines x knob values on Ray: CSV, JSON, heat map.")
    w.add_argument("--checkpoints", nargs="+", required=True, help="what eval takes: model_*.pt files, run directories, shipped folders or pretrained:NAME "
                   "(each read once, before anything starts)")
    w.add_argument("--engines", nargs="+", choices=BACKENDS, default=list(BACKENDS))
    w.add_argument("--friction", nargs="+", type=float, metavar="MU", help="ground friction values")
    w.add_argument("--amplitude", nargs="+", type=float, metavar="M", help="terrain amplitudes (m)")
    w.add_argument("--mass-scale", nargs="+", type=float, metavar="S", help="total mass scales")
    w.add_argument("--gain-scale", nargs="+", type=float, metavar="S", help="servo gain (kp) scales")
    w.add_argument("--terrains", metavar="DIR", help="a terrain set: one episode per terrain in every cell")
    w.add_argument("--episodes", type=positive_int, default=10, help="per cell (with --terrains: at most)")
    w.add_argument("--seed", type=int, default=0)
    w.add_argument("--stochastic", action="store_true", help="sample actions instead of the most likely")
    w.add_argument("--shard-size", type=positive_int, default=16, help="terrains per unit")
    w.add_argument("--jobs", type=positive_int, default=None,
                   help="units at once, one core each (default: one per core; 1: in this process, no Ray)")
    w.add_argument("--address", help="a running Ray cluster (default: RAY_ADDRESS, else Ray started here)")
    w.add_argument("--out", required=True, metavar="DIR")
    w.set_defaults(func=run)
    return w


def run(args) -> int:
    from skatesim.train.evaluation.sweep import sweep
    from skatesim.train.jobs.units import JobRunner

    knobs = {k: v for k, v in (("friction", args.friction), ("amplitude", args.amplitude),
                               ("mass", args.mass_scale), ("gain", args.gain_scale)) if v}
    rows = sweep(args.checkpoints, args.engines, knobs, args.out, episodes=args.episodes, seed=args.seed,
                 stochastic=args.stochastic, terrains=args.terrains, shard_size=args.shard_size,
                 runner=JobRunner.for_jobs(args.jobs, args.address, what="cells"))
    failed = sum("error" in r.metrics for r in rows)
    diverged = sum(1 for r in rows if r.metrics.get("diverged"))
    print(f"{len(rows)} cells ({failed} failed, {diverged} with diverged episodes): "
          f"{args.out}/sweep.md, sweep.csv, sweep.json, sweep.png")
    return 0
