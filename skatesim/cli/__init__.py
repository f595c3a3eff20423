"""skatesim: train a skating quadruped in task space or joint space, evaluate it in
MuJoCo and PyBullet, export it, and reproduce Bellegarda & Byl's comparison.

One module per subcommand (skatesim/cli/<name>.py): ``register(sub)`` adds its parser and
``run(args) -> int`` handles it with a call into the library. A subcommand's module imports
the library it runs inside ``run``, on purpose: building the parser loads no torch, simulator
or Ray, so ``skatesim --help`` and a command's ``--help`` answer in about a second. Bad input ends with one line
naming the problem and exit status 2. Long work reports progress on stderr (``--quiet``
silences it); results go to stdout.
"""
from __future__ import annotations

import argparse
import sys

from skatesim import __version__
from skatesim.cli import (
    ablation,
    average,
    compare_systems,
    crosscheck,
    eval_checkpoints,
    export,
    openloop,
    play,
    pretrained,
    report,
    reproduce,
    sweep,
    terrain,
    train,
    view,
    warp_warmup,
)
from skatesim.cli import eval as evaluate
from skatesim.cli.common import SkateParser, given_options, run_one_line_errors

# the order `skatesim --help` lists them in
SUBCOMMANDS = (openloop.register, train.register, evaluate.register, average.register, eval_checkpoints.register,
               export.register, play.register, view.register, crosscheck.register, warp_warmup.register,
               reproduce.register, ablation.register, sweep.register, pretrained.add_pretrained_commands,
               terrain.register, compare_systems.register, report.register)


def build_parser() -> argparse.ArgumentParser:
    """The ``skatesim`` argument parser: every subcommand with its options and defaults."""
    p = SkateParser(prog="skatesim", description=__doc__.split("\n\n")[0],
                    formatter_class=argparse.RawDescriptionHelpFormatter, allow_abbrev=False)
    p.add_argument("--version", action="version", version=f"skatesim {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for register in SUBCOMMANDS:
        register(sub)
    return p


def main(argv=None) -> int:
    """Run the ``skatesim`` command; returns its exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    args.given = given_options(args, argv)
    return run_one_line_errors(parser, args)
