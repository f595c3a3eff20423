"""``skatesim play``: render a policy (or the open-loop gait) to a video."""
from __future__ import annotations

import argparse

from skatesim.backends.engines import BACKENDS
from skatesim.cli.common import CliError, command, print_json
from skatesim.progress import Progress
from skatesim.systems import SYSTEMS


def register(sub) -> argparse.ArgumentParser:
    v = command(sub, "play", "render a policy (or the open-loop gait) to a video", run)
    v.add_argument("--checkpoint", help="omit to play the open-loop gait")
    v.add_argument("--system", choices=SYSTEMS, default="ss", help="robot of the open-loop gait")
    v.add_argument("--backend", choices=BACKENDS, default="mujoco")
    v.add_argument("--video", required=True, metavar="OUT.mp4")
    v.add_argument("--seconds", type=float, default=10.0)
    v.add_argument("--stochastic", action="store_true", help="sample actions instead of the most likely")
    v.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return v


def run(args) -> int:
    from skatesim.train.deploy.video import play

    if args.checkpoint and "system" in args.given:
        raise CliError("--system picks the open-loop gait's robot; with --checkpoint the policy's run fixes it")
    bar = Progress("play", 0, "frames", quiet=args.quiet)
    res = play(args.checkpoint, backend=args.backend, video=args.video, seconds=args.seconds,
               stochastic=args.stochastic, system=args.system, progress=bar)
    print_json(res)
    return 0
