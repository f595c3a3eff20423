"""``skatesim average``: average a run's saved weights into one checkpoint."""
from __future__ import annotations

import argparse

from skatesim.cli.common import command, positive_int


def register(sub) -> argparse.ArgumentParser:
    a = command(sub, "average", "average a run's saved weights into one checkpoint (as TrainConfig.average_from "
                "does when training ends); the run is untouched", run)
    a.add_argument("--run", required=True, help="a run directory")
    a.add_argument("--average-from", type=float, default=0.5,
                   help="average the checkpoints saved from this fraction of the way to the newest one on")
    a.add_argument("--every", type=positive_int, default=None,
                   help="iterations between the checkpoints averaged (default: the run's save_interval)")
    a.add_argument("--out", required=True, help="the checkpoint file to write")
    return a


def run(args) -> int:
    from skatesim.train.ppo.averaging import write_average

    its = write_average(args.run, args.out, args.average_from, args.every)
    print(f"{args.out}: the mean of {len(its)} checkpoints of {args.run} (iterations {', '.join(map(str, its))})")
    return 0
