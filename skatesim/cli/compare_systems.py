"""``skatesim compare-systems``: replay one sequence of skate references on two systems."""
from __future__ import annotations

import argparse

from skatesim.backends.engines import BACKENDS
from skatesim.cli.common import command, print_json


def register(sub) -> argparse.ArgumentParser:
    p = command(sub, "compare-systems",
                "replay one sequence of skate references on two systems and compare how each tracks it", run)
    p.add_argument("--a", default="ss", help="first system: ss, fs-cs, fs-cs-table, or ROBOT[:IK_MODE]")
    p.add_argument("--b", default="fs-cs", help="second system (as --a)")
    p.add_argument("--backend", choices=BACKENDS, default="mujoco")
    p.add_argument("--references", default="gait",
                   help="gait | chirp-AXIS | step-AXIS (AXIS in x, y, z, phi) | policy:NAME (a shipped ss policy)")
    p.add_argument("--seconds", type=float, default=10.0,
                   help="length of the gait, chirp or step, or of the policy's episode at most (s)")
    p.add_argument("--amplitude", type=float, default=0.05, help="chirp amplitude / step size (m or rad)")
    p.add_argument("--quantise", type=float, default=None, help="round the references to this lattice step")
    p.add_argument("--figure", metavar="PNG", help="write the comparison plot here")
    p.add_argument("--json", action="store_true", help="print the reports as JSON instead of the table")
    return p


def run(args) -> int:
    from skatesim.analysis.command import comparison, comparison_data
    from skatesim.analysis.tracking import format_table
    from skatesim.train.ppo.policy import load_pretrained

    c = comparison(args, load_pretrained)
    if args.json:
        print_json(comparison_data(c))
    else:
        print(format_table(c))
    return 0
