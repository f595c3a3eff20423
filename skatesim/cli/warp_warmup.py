"""``skatesim warp-warmup``: compile the MuJoCo Warp kernels once (cached for later runs)."""
from __future__ import annotations

import argparse
import sys

from skatesim.cli.common import command, print_json


def register(sub) -> argparse.ArgumentParser:
    ww = command(sub, "warp-warmup", "compile the MuJoCo Warp kernels once (cached for later runs)", run)
    ww.add_argument("--device", default=None, help="Warp device: cpu, cuda:0 (default: Warp's preferred one)")
    ww.add_argument("--cache-dir", default=None, help="kernel cache (default $WARP_CACHE_PATH or ~/.cache/warp)")
    return ww


def run(args) -> int:
    from skatesim.backends.warp_batch import default_cache_dir
    from skatesim.warmup import warmup

    rows = warmup(device=args.device, cache_dir=args.cache_dir, progress=lambda line: print(line, file=sys.stderr))
    print_json({"cache_dir": args.cache_dir or default_cache_dir(), "scenes": rows})
    return 0
