"""``skatesim view``: run a policy live in MuJoCo's interactive viewer."""
from __future__ import annotations

import argparse
import sys

from skatesim.backends.engines import BACKENDS
from skatesim.cli.common import command


def register(sub) -> argparse.ArgumentParser:
    w = command(sub, "view", "run a policy live in MuJoCo's interactive viewer (needs a display)", run)
    w.add_argument("--checkpoint", required=True, help="a model_*.pt, a run directory or its checkpoints/")
    w.add_argument("--backend", choices=BACKENDS, default="mujoco",
                   help="engine stepping the physics (the viewer draws MuJoCo's model of the state)")
    w.add_argument("--seconds", type=float, default=None, help="stop after this long (default: until closed)")
    w.add_argument("--stochastic", action="store_true", help="sample actions instead of the most likely")
    return w


def run(args) -> int:
    from skatesim.train.deploy.view import NoDisplayError, view

    try:
        view(args.checkpoint, backend=args.backend, seconds=args.seconds, stochastic=args.stochastic)
    except NoDisplayError as e:
        print(f"skatesim view: {e}", file=sys.stderr)
        return 1
    return 0
