"""The `skatesim` command line. Subcommands import their modules lazily."""
from __future__ import annotations

import argparse
import json
import sys

from skatesim.backends.base import BACKENDS
from skatesim.systems import SYSTEMS


def _openloop(args) -> int:
    from skatesim.openloop import plot_skates, run_openloop

    res = run_openloop(args.system, args.backend, args.steps, record=bool(args.plot))
    if args.plot:
        plot_skates(res, args.plot)
    if args.json:
        print(json.dumps(res.summary()))
    else:
        s = res.summary()
        print(f"{s['system']} on {s['backend']}: {s['distance_x_m']:.2f} m forward in {s['seconds']:.1f} s "
              f"({s['mean_speed_mps']:.2f} m/s), lateral {s['lateral_y_m']:+.2f} m, "
              f"heading drift {s['heading_drift_rad']:+.3f} rad, fell: {s['fell']}")
    return 0


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return v


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="skatesim", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    o = sub.add_parser("openloop", help="run the hand-designed open-loop gait")
    o.add_argument("--system", choices=("ss", "fs-cs"), default="ss")
    o.add_argument("--backend", choices=BACKENDS, default="mujoco")
    o.add_argument("--steps", type=_positive_int, default=1000)
    o.add_argument("--json", action="store_true", help="print one JSON object")
    o.add_argument("--plot", metavar="PNG", help="plot skate y and phi over the first 15 s")
    o.set_defaults(func=_openloop)

    try:
        from skatesim.terrain.cli import add_terrain_commands
    except ImportError:  # pragma: no cover - terrain module missing
        pass
    else:
        add_terrain_commands(sub)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as e:
        parser.exit(2, f"skatesim {args.command}: error: {e}\n")


if __name__ == "__main__":
    sys.exit(main())
