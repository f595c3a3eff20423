"""``skatesim crosscheck``: the physics checks in every engine, side by side."""
from __future__ import annotations

import argparse

from skatesim.backends.engines import BACKENDS
from skatesim.cli.common import command, positive_int, print_json


def register(sub) -> argparse.ArgumentParser:
    c = command(sub, "crosscheck", "the physics checks in every engine, side by side", run)
    c.add_argument("--steps", type=positive_int, default=1000, help="open-loop gait control steps")
    c.add_argument("--engines", nargs="+", choices=BACKENDS, default=list(BACKENDS),
                   help="engines to check (MuJoCo C always runs: it is the reference)")
    c.add_argument("--json", action="store_true", help="print one JSON object")
    return c


def run(args) -> int:
    from skatesim.backends.engines import REFERENCE_ENGINE
    from skatesim.crosscheck import format_table, run_crosscheck

    others = [e for e in args.engines if e != REFERENCE_ENGINE]
    res = run_crosscheck(args.steps, engines=(REFERENCE_ENGINE, *others))
    if args.json:
        print_json(res)
    else:
        print(format_table(res))
    return 0
