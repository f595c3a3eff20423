"""``skatesim openloop``: run the hand-designed open-loop gait."""
from __future__ import annotations

import argparse

from skatesim.backends.engines import BACKENDS
from skatesim.cli.common import command, positive_int, print_json


def register(sub) -> argparse.ArgumentParser:
    o = command(sub, "openloop", "run the hand-designed open-loop gait", run)
    o.add_argument("--system", choices=("ss", "fs-cs"), default="ss")
    o.add_argument("--backend", choices=BACKENDS, default="mujoco")
    o.add_argument("--steps", type=positive_int, default=1000, help="control steps")
    o.add_argument("--json", action="store_true", help="print one JSON object")
    o.add_argument("--plot", metavar="PNG", help="plot skate y and phi over the first 15 s")
    return o


def run(args) -> int:
    from skatesim.openloop import plot_skates, run_openloop

    res = run_openloop(args.system, args.backend, args.steps, record=bool(args.plot))
    if args.plot:
        plot_skates(res, args.plot)
    s = res.summary()
    if args.json:
        print_json(s)
    else:
        print(f"{s['system']} on {s['backend']}: {s['distance_x_m']:.2f} m forward in {s['seconds']:.1f} s "
              f"({s['mean_speed_mps']:.2f} m/s), lateral {s['lateral_y_m']:+.2f} m, "
              f"heading drift {s['heading_drift_rad']:+.3f} rad, fell: {s['fell']}")
    return 0
