"""``skatesim report``: rebuild a results directory's tables and figures from its committed data."""
from __future__ import annotations

import argparse

from skatesim.cli.common import command


def register(sub) -> argparse.ArgumentParser:
    p = command(sub, "report", "rebuild every table and figure of a results directory (for example "
                "docs/results-2026-12-14) from the JSON data committed in it", run)
    p.add_argument("dir", metavar="DIR", help="the results directory")
    p.add_argument("--only", nargs="+", default=(), metavar="FOLDER",
                   help="rebuild only these folders of DIR (default: every folder with a generator)")
    return p


def run(args) -> int:
    from skatesim.train.experiments.results_folders import rebuild

    for path in rebuild(args.dir, tuple(args.only)):
        print(path)
    return 0
