"""Which options a command line wrote (``args.given``), found without argparse's private API:
a value equal to the default still counts as written, ``--flag=value`` too, and nothing that was
left to its default does."""
import pytest

from skatesim.cli import build_parser
from skatesim.cli.common import given_options


@pytest.mark.parametrize("argv, written", [
    (["train", "--out", "r"], {"out"}),
    (["train", "--seed", "0", "--steps=100000", "--out", "r"], {"seed", "steps", "out"}),  # the defaults' values
    (["train", "--resume", "--set", "ppo.gamma=0.9", "--set", "seed=1", "--out", "r"], {"resume", "set", "out"}),
    (["play", "--video", "v.mp4", "--system", "ss"], {"video", "system"}),
    (["eval", "--checkpoint", "c", "--terrains", "train"], {"checkpoint", "terrains"}),  # a value naming a command
])
def test_given_options_are_the_ones_written(argv, written):
    args = build_parser().parse_args(argv)
    assert given_options(args, argv) == written


def test_parsing_again_leaves_the_parsed_values_as_they_were():
    argv = ["train", "--num-envs", "8", "--out", "r"]
    args = build_parser().parse_args(argv)
    before = dict(vars(args))
    given_options(args, argv)
    assert vars(args) == before and args.steps == 100_000 and args.num_envs == 8
