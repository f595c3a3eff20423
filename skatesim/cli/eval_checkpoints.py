"""``skatesim eval-checkpoints``: evaluate a run's checkpoints one by one on the same terrains."""
from __future__ import annotations

import argparse

from skatesim.cli.common import command, evaluation_flags, positive_int
from skatesim.progress import Progress


def register(sub) -> argparse.ArgumentParser:
    c = command(sub, "eval-checkpoints", "evaluate a run's checkpoints one by one on the same terrains "
                "(curve.json / .md / .png)", run)
    c.add_argument("--runs", nargs="+", required=True, metavar="RUN", help="run directories (distinct names)")
    c.add_argument("--out", required=True, metavar="DIR", help="where the curve and its kept cells go")
    c.add_argument("--every", type=positive_int, help="every N-th iteration's checkpoint (default: all on disk); "
                   "the last is always included")
    c.add_argument("--from-iteration", type=int, default=0, metavar="IT", help="skip checkpoints before IT")
    evaluation_flags(c, episodes=100)  # each checkpoint evaluated as eval would
    c.add_argument("--jobs", type=positive_int, default=1, help="CPUs of a local Ray instance the evaluations share (1: in this "
                   "process; RAY_ADDRESS joins a cluster)")
    c.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return c


def run(args) -> int:
    from skatesim.train.evaluation.checkpoint_curve import (
        CurveSettings,
        checkpoint_curve,
        run_checkpoints,
    )

    total = sum(len(run_checkpoints(r, args.every, args.from_iteration)) for r in args.runs)
    bar = Progress("eval-checkpoints", total, "checkpoints", quiet=args.quiet)
    settings = CurveSettings(backend=args.backend, episodes=args.episodes, terrains=args.terrains,
                             stochastic=args.stochastic, seed=args.seed)
    curve = checkpoint_curve(args.runs, args.out, settings, every=args.every, start=args.from_iteration,
                             jobs=args.jobs, progress=bar.update)
    print(f"{args.out}/curve.md, curve.json, curve.png: {total} checkpoints of {len(curve['runs'])} runs")
    return 0
