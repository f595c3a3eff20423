"""The full preset's amplitude part (section 6 of the report) on a given ss policy, outside
`reproduce`: the ss skate-straight policy on ss and on fs-cs (zero-shot, IK table) over the
full preset's amplitudes, 10 deterministic episodes per point, seed 21, per engine.

    python benchmarks/amplitude_sweep_full.py [--checkpoint pretrained:straight_ss_mujoco_paper]
                                              [--backends mujoco pybullet] [--out amplitude_sweep.json]

docs/results-2026-12-14 section 6 was measured this way (MuJoCo about 30 min and PyBullet
about 12 min on one core); the figure is `train.amplitude.plot_amplitude_sweep` of the rows.
"""
from __future__ import annotations

import argparse
import json
import time

from skatesim.train.evaluation.amplitude import amplitude_sweep, amplitude_table, plot_amplitude_sweep
from skatesim.train.experiments.reproduce import ReproduceConfig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default="pretrained:straight_ss_mujoco_paper")
    ap.add_argument("--backends", nargs="+", default=["mujoco", "pybullet"])
    ap.add_argument("--out", default="amplitude_sweep.json")
    args = ap.parse_args()
    rc = ReproduceConfig.preset("full")
    t0 = time.perf_counter()
    rows = amplitude_sweep(args.checkpoint, rc.sweep_amplitudes, tuple(args.backends), rc.sweep_episodes, workers=1)
    with open(args.out, "w") as f:
        json.dump(rows, f, indent=1)
    plot_amplitude_sweep(rows, args.out.rsplit(".", 1)[0] + ".png")
    print("\n".join(amplitude_table(rows)))
    print(f"{time.perf_counter() - t0:.0f} s; written: {args.out}")


if __name__ == "__main__":
    main()
