"""Physics steps per second of a MuJoCo batch, through the backend, beside a
plain single-thread ``mj_step`` loop over the same 64 models in the same run.

    python benchmarks/bench_physics.py [--robot simple] [--envs 64] [--seconds 3]

Prints a table and one JSON line. Ratios are against the plain loop measured
in this run (these machines are noisy; absolute numbers drift).
"""
from __future__ import annotations

import argparse
import json
import time

import mujoco
import numpy as np

from skatesim.backends.mujoco_batch import MujocoBatch
from skatesim.description import Scene
from skatesim.robots import load_robot


def plain_loop(sim: MujocoBatch, control_steps: int) -> float:
    datas = []
    for i, m in enumerate(sim.models):
        d = mujoco.MjData(m)
        mujoco.mj_setState(m, d, sim._state[i], mujoco.mjtState.mjSTATE_FULLPHYSICS)
        d.ctrl[:] = sim.references[i]
        datas.append(d)
    t0 = time.perf_counter()
    for _ in range(control_steps):
        for m, d in zip(sim.models, datas):
            for _ in range(sim.scene.decimation):
                mujoco.mj_step(m, d)
    return time.perf_counter() - t0


def backend_loop(sim: MujocoBatch, control_steps: int) -> float:
    targets = sim.references.copy()
    sim.step(targets)  # warm-up (allocations, thread pool)
    t0 = time.perf_counter()
    for _ in range(control_steps):
        sim.step(targets)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="simple", choices=("simple", "robosimian"))
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--control-steps", type=int, default=50)
    args = ap.parse_args()
    scene = Scene(load_robot(args.robot))
    n, k = args.envs, args.control_steps
    phys = n * k * scene.decimation
    results = {}
    sim1 = MujocoBatch(scene, n, num_threads=1)
    results["plain_mj_step_1thread"] = phys / plain_loop(sim1, k)
    results["backend_1thread"] = phys / backend_loop(sim1, k)
    sim1.close()
    sim2 = MujocoBatch(scene, n, num_threads=2)
    results["backend_2threads"] = phys / backend_loop(sim2, k)
    sim2.close()
    base = results["plain_mj_step_1thread"]
    print(f"{args.robot}, {n} envs, {k} control steps x {scene.decimation} physics steps")
    print(f"{'route':<24}{'physics steps/s':>18}{'ratio':>8}")
    for name, v in results.items():
        print(f"{name:<24}{v:>18,.0f}{v / base:>8.2f}")
    print(json.dumps({"robot": args.robot, "envs": n, **{k_: round(v) for k_, v in results.items()},
                      "ratio_1thread": round(results["backend_1thread"] / base, 3),
                      "ratio_2threads": round(results["backend_2threads"] / base, 3)}))


if __name__ == "__main__":
    main()
