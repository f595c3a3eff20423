"""``skatesim reproduce``: run the paper's comparison end to end and write DIR/report.md."""
from __future__ import annotations

import argparse

from skatesim.backends.engines import BACKENDS
from skatesim.cli.common import command, positive_int


def register(sub) -> argparse.ArgumentParser:
    r = command(sub, "reproduce", "run the paper's comparison end to end and write DIR/report.md", run)
    size = r.add_mutually_exclusive_group()
    size.add_argument("--quick", action="store_true", help="the main job: ss trained live to a stated speed, the shipped "
                      "policies evaluated now (under 10 minutes on 2 cores)")
    size.add_argument("--smoke", action="store_true", help="tiny sizes, for tests (about a minute)")
    size.add_argument("--preset", choices=("full", "quick", "smoke", "gpu"), default="full",
                      help="named sizes (default full; gpu: full size on the Warp backend, 4096 envs per run)")
    r.add_argument("--device", default=None,
                   help="Warp device of the warp runs (the gpu preset's default: cuda:0)")
    r.add_argument("--backends", nargs="+", choices=BACKENDS, default=None,
                   help="engines for the cross-engine part (default both)")
    r.add_argument("--jobs", type=positive_int, default=None,
                   help="units (training runs, evaluations, quick tasks) this many at a time, one core each "
                        "(default: one per core; 1: in this process, no Ray)")
    r.add_argument("--report-only", action="store_true",
                   help="write DIR/report.md from the parts finished so far; run nothing")
    r.add_argument("--address", help="a running Ray cluster (default: RAY_ADDRESS, else Ray started here)")
    r.add_argument("--out", required=True, metavar="DIR")
    return r


def run(args) -> int:
    from skatesim.train.experiments.reproduce import reproduce

    preset = "smoke" if args.smoke else "quick" if args.quick else args.preset
    print(reproduce(args.out, preset, backends=args.backends, report_only=args.report_only, jobs=args.jobs,
                    address=args.address, device=args.device))
    return 0
