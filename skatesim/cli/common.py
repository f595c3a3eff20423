"""What every subcommand shares: the parser class whose help shows each default, how a
subcommand is added, strict-JSON output, which options the command line wrote, and the
one-line error with exit status 2."""
from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
from typing import Callable

from skatesim.backends.base import SimulationError
from skatesim.backends.engines import BACKENDS
from skatesim.train.runs.rundir import RunDirLocked
from skatesim.validation import positive_int_arg

positive_int = positive_int_arg()

# what a command may raise for bad input or a failed file: one line naming it, exit 2
# (OSError's line holds the path and errno)
ONE_LINE_ERRORS = (ValueError, OSError, RunDirLocked, SimulationError)

DEFAULT_HELP = "(default: %(default)s)"


class CliError(ValueError):
    """A command line that cannot be honoured as written (exit 2, one line)."""


class SkateParser(argparse.ArgumentParser):
    """An argument parser whose --help lists each option's default, unless its help text already
    says what the default is. Its subcommands' parsers are of this class too (argparse makes a
    subparser of the class of the parser that holds it)."""

    def __init__(self, *args, formatter_class=argparse.HelpFormatter, **kwargs):
        # the help texts carry their defaults already (add_argument); appending again would repeat them
        if formatter_class is argparse.ArgumentDefaultsHelpFormatter:
            formatter_class = argparse.HelpFormatter
        super().__init__(*args, formatter_class=formatter_class, **kwargs)

    def add_argument(self, *args, **kwargs) -> argparse.Action:
        action = super().add_argument(*args, **kwargs)
        action.help = help_with_default(action)
        return action

    def add_argument_group(self, *args, **kwargs):
        return _showing_defaults(super().add_argument_group(*args, **kwargs))

    def add_mutually_exclusive_group(self, **kwargs):
        return _showing_defaults(super().add_mutually_exclusive_group(**kwargs))


def _showing_defaults(group):
    """``group`` whose add_argument puts the default in the help text as the parser's does."""
    add = group.add_argument

    def add_argument(*args, **kwargs) -> argparse.Action:
        action = add(*args, **kwargs)
        action.help = help_with_default(action)
        return action

    group.add_argument = add_argument
    return group


def help_with_default(action: argparse.Action) -> str | None:
    """``action``'s help text with "(default: ...)" appended where it does not say its default."""
    text = action.help
    if action.default is argparse.SUPPRESS or text is argparse.SUPPRESS:
        return text
    if text is None:
        return DEFAULT_HELP if action.option_strings else None
    shows = action.option_strings or action.nargs in (argparse.OPTIONAL, argparse.ZERO_OR_MORE)
    if text.strip() and shows and "default" not in text.lower():
        return f"{text} {DEFAULT_HELP}"
    return text


def command(sub, name: str, summary: str, run: Callable[[argparse.Namespace], int]) -> argparse.ArgumentParser:
    """A subcommand whose --help shows its one-line summary and every default; ``run(args)``
    handles it."""
    p = sub.add_parser(name, help=summary, description=summary[0].upper() + summary[1:] + ".",
                       allow_abbrev=False)
    p.set_defaults(func=run, subparser=p)
    return p


def evaluation_flags(p: argparse.ArgumentParser, episodes: int) -> None:
    """How a policy is evaluated: eval's flags, shared by eval-checkpoints."""
    p.add_argument("--backend", choices=BACKENDS, default="mujoco")
    p.add_argument("--episodes", type=positive_int, default=episodes)
    p.add_argument("--terrains", metavar="DIR", help="a terrain set (skatesim terrain generate)")
    p.add_argument("--stochastic", action="store_true", help="sample actions instead of the most likely")
    p.add_argument("--seed", type=int, default=0)


def flag(dest: str) -> str:
    """The option that sets ``dest``: ``num_envs`` -> ``--num-envs``."""
    return "--" + dest.replace("_", "-")


def given_options(args: argparse.Namespace, argv: list[str]) -> set[str]:
    """The dests of the options written on the command line (abbreviations are off).

    The subcommand's parser reads its part of ``argv`` again into a namespace that holds every
    dest already (as None): argparse fills a default in only where a dest is missing, so what
    is set afterwards is what was written."""
    parser = getattr(args, "subparser", None)
    if parser is None:
        return set()
    written = argparse.Namespace(**dict.fromkeys(vars(args)))
    parser.parse_args(argv[argv.index(args.command) + 1:], written)
    return {dest for dest, value in vars(written).items() if value is not None}


def json_safe(x):
    """``x`` with NaN and infinities as None, so the output is strict JSON."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    return x


def print_json(obj) -> None:
    """Print one strict-JSON object (null, never NaN)."""
    print(json.dumps(json_safe(obj), allow_nan=False))


def success_named(d: dict) -> dict:
    """Train and eval summaries name success the same way: ``success_rate``, null where the
    task has none."""
    d = dict(d)
    if d.get("success_rate", "") == "":
        d["success_rate"] = None
    return d


def progress_to_stderr(work: Callable, *args, **kwargs):
    """Run ``work`` with whatever it prints on stderr, so stdout holds the command's result alone."""
    with contextlib.redirect_stdout(sys.stderr):
        return work(*args, **kwargs)


def run_one_line_errors(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """Run the parsed command; bad input or a failed file ends with one line and exit status 2."""
    try:
        return int(args.func(args) or 0)
    except ONE_LINE_ERRORS as e:
        parser.exit(2, f"skatesim {args.command}: error: {e}\n")
