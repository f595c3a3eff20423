"""The shipped ss policy zero-shot on fs-cs with either reference slew, and the shipped fs-cs
policy with either (issue 49): forward speed and return, through the evaluation library.

    nice -n 10 python benchmarks/reference_slew_transfer.py --backend mujoco --episodes 10

Prints one JSON line per case (policy, system, reference_slew, mean forward speed, return, fell rate).
"""
from __future__ import annotations

import argparse
import json
import time

from skatesim.train.evaluation.evaluate import evaluate

SS, FSCS = "pretrained:straight_ss_mujoco_paper", "pretrained:straight_fs-cs_mujoco_paper"
CASES = ((SS, {}), (SS, {"system": "fs-cs"}), (SS, {"system": "fs-cs", "reference_slew": "task"}),
         (FSCS, {}), (FSCS, {"reference_slew": "task"}))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--backend", default="mujoco")
    p.add_argument("--episodes", type=int, default=10)
    args = p.parse_args()
    for checkpoint, overrides in CASES:
        t = time.time()
        r = evaluate(checkpoint, backend=args.backend, episodes=args.episodes, overrides=overrides)
        print(json.dumps({"policy": checkpoint, "backend": args.backend, "overrides": overrides,
                          "system": r.get("evaluated_on", overrides.get("system")),
                          "mean_forward_speed_mps": r["mean_forward_speed_mps"], "mean_return": r["mean_return"],
                          "fell_rate": r["fell_rate"], "episodes": r["episodes"],
                          "wall_s": round(time.time() - t, 1)}), flush=True)


if __name__ == "__main__":
    main()
