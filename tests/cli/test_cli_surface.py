"""The command line's surface: every subcommand (nested ones too) with its options' strings, dest,
nargs, defaults, choices, required and metavar, compared with tests/cli/cli_surface.json.

The snapshot was written from the parser before the CLI became one module per subcommand. A
change of a flag on purpose regenerates it: ``python tests/cli/test_cli_surface.py --write``.
argparse has no public way to list a parser's options, so this test (and only it) reads its
``_actions``.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from skatesim.cli import build_parser

SNAPSHOT = Path(__file__).with_name("cli_surface.json")


def _plain(x):
    """``x`` as JSON holds it (tuples as lists, anything else by its repr)."""
    if x is None or isinstance(x, (bool, int, float, str)):
        return x
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    return repr(x)


def _option(a: argparse.Action) -> dict:
    return {"option_strings": list(a.option_strings), "dest": a.dest, "action": type(a).__name__,
            "nargs": _plain(a.nargs), "default": _plain(a.default), "const": _plain(a.const),
            "choices": _plain(None if a.choices is None else list(a.choices)), "required": a.required,
            "metavar": _plain(a.metavar)}


def surface(parser: argparse.ArgumentParser, name: str = "skatesim", out: dict | None = None) -> dict:
    """``{"skatesim train": {"subcommands": [...], "options": [...]}, ...}`` for every parser."""
    out = {} if out is None else out
    entry = {"subcommands": [], "options": []}
    out[name] = entry
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            entry["subcommands"] = list(a.choices)
            entry["subcommand_dest"] = a.dest
            entry["subcommand_required"] = a.required
            for child_name, child in a.choices.items():
                surface(child, f"{name} {child_name}", out)
        else:
            entry["options"].append(_option(a))
    return out


def test_every_subcommand_and_flag_is_as_the_snapshot_says():
    now = surface(build_parser())
    saved = json.loads(SNAPSHOT.read_text())
    assert list(now) == list(saved), "the subcommands differ (order included)"
    for name in saved:
        assert now[name] == saved[name], f"'{name}' differs from tests/cli/cli_surface.json"


def test_the_snapshot_covers_every_subcommand_of_the_command():
    saved = json.loads(SNAPSHOT.read_text())
    top = saved["skatesim"]["subcommands"]
    assert top[:3] == ["openloop", "train", "eval"] and {"pretrained", "terrain", "sweep"} <= set(top)
    assert {"list", "check", "export"} <= set(saved["skatesim pretrained"]["subcommands"])
    assert saved["skatesim terrain"]["subcommands"] == ["generate", "mesh", "show"]
    assert any(o["option_strings"] == ["--resume"] for o in saved["skatesim train"]["options"])


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python tests/cli/test_cli_surface.py --write  (regenerates cli_surface.json)")
    SNAPSHOT.write_text(json.dumps(surface(build_parser()), indent=1) + "\n")
    print(SNAPSHOT)
