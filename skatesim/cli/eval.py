"""``skatesim eval``: evaluate a checkpoint for whole episodes."""
from __future__ import annotations

import argparse

from skatesim.cli.common import (
    command,
    evaluation_flags,
    positive_int,
    print_json,
    success_named,
)
from skatesim.progress import Progress


def register(sub) -> argparse.ArgumentParser:
    e = command(sub, "eval", "evaluate a checkpoint for whole episodes", run)
    e.add_argument("--checkpoint", required=True, help="a model_*.pt file, a run directory or its checkpoints/")
    evaluation_flags(e, episodes=10)
    e.add_argument("--workers", type=positive_int, default=1, help="processes stepping the simulator")
    e.add_argument("--json", action="store_true", help="print one JSON object")
    e.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return e


def run(args) -> int:
    from skatesim.train.evaluation.evaluate import evaluate

    bar = Progress("eval", args.episodes, "episodes", quiet=args.quiet)
    res = evaluate(args.checkpoint, backend=args.backend, episodes=args.episodes, terrains=args.terrains,
                   stochastic=args.stochastic, seed=args.seed, overrides={"num_workers": args.workers},
                   on_episode=bar.update)
    res = success_named(res)
    if args.json:
        print_json(res)
    else:
        succ = f", success {res['success_rate']:.2f}" if res["success_rate"] is not None else ""
        speed = res["mean_forward_speed_mps"]
        speed = "none (every episode diverged)" if speed is None else f"{speed:.2f} m/s"
        n = res.get("diverged", 0)
        why = "; ".join(f"{k}: {c}" for k, c in (res.get("divergence_reasons") or {}).items())
        div = f"; {n} diverged ({why}), speed over the others" if n else ""
        print(f"{res['episodes']} episodes on {res['backend']}: mean return {res['mean_return']:.2f}, "
              f"forward speed {speed}{succ}{div}")
    return 0
