"""Control steps per second of an env batch on PyBullet beside MuJoCo, on the same
scene (simple system and full robot, N environments), as a ratio in one run.

    python benchmarks/bench_backends.py [--envs 64] [--steps 20] [--workers 2]

Both step the same description with the same servo law, dt and decimation;
MuJoCo uses ``mujoco.rollout`` on 2 threads, PyBullet one DIRECT client per env.
The last column is PyBullet with the envs split over ``--workers`` processes
(backends/parallel.py) against PyBullet in one process, measured in the same run.
"""
from __future__ import annotations

import argparse
import json
import time

from skatesim.backends.engines import make_backend
from skatesim.description import Scene
from skatesim.robots import load_robot


def rate(engine: str, robot: str, n: int, steps: int, workers: int = 1) -> float:
    with make_backend(engine, Scene(load_robot(robot)), n, workers=workers) as sim:
        targets = sim.references.copy()
        sim.step(targets)
        t0 = time.perf_counter()
        for _ in range(steps):
            sim.step(targets)
        return steps * n / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    out = []
    for robot in ("simple", "robosimian"):
        mj = rate("mujoco", robot, args.envs, args.steps * 5)
        pb = rate("pybullet", robot, args.envs, args.steps)
        pbw = rate("pybullet", robot, args.envs, args.steps, workers=args.workers)
        out.append({"robot": robot, "envs": args.envs, "mujoco_control_steps_per_s": round(mj),
                    "pybullet_control_steps_per_s": round(pb), "pybullet_over_mujoco": round(pb / mj, 3),
                    "workers": args.workers, "pybullet_workers_control_steps_per_s": round(pbw),
                    "pybullet_workers_over_one_process": round(pbw / pb, 3)})
        print(f"{robot:<11} mujoco {mj:>9,.0f}/s  pybullet {pb:>8,.0f}/s  pybullet/mujoco {pb / mj:.3f}  "
              f"pybullet x{args.workers} workers {pbw:>8,.0f}/s ({pbw / pb:.2f}x one process)", flush=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
