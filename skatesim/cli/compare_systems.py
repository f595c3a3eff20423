"""``skatesim compare-systems``: replay one sequence of skate references on two systems."""
from __future__ import annotations

import argparse

from skatesim.analysis.command import HELP, add_arguments
from skatesim.cli.common import command


def register(sub) -> argparse.ArgumentParser:
    p = command(sub, "compare-systems", HELP, run)
    add_arguments(p)
    return p


def run(args) -> int:
    from skatesim.analysis.command import run as compare_systems
    from skatesim.train.ppo.policy import load_pretrained

    return compare_systems(args, load_pretrained)
