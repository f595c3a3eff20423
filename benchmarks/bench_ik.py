"""Cost of one control step of skate IK, per mode, beside one control step of physics.

For N environments (default 64) and the full RoboSimian:

- physics: ``MujocoBatch(Scene(robot), N, num_threads=1).step(targets)``, one
  control step (``decimation`` physics steps, 10 by default);
- function: IK solved every call, warm-started, along a moving gait-like
  trajectory (y and phi sinusoids, a quarter period apart between limbs,
  each env at its own phase; about one lattice step per control step);
- table: lookup of the same trajectory snapped to the action lattice;
- cache: the snapped trajectory after one warm-up pass filled the cache.

Prints a small table and one JSON line. The goal is function under 25 % and
table under 5 % of physics.

    python benchmarks/bench_ik.py [--envs 64] [--steps 100]
"""
from __future__ import annotations

import argparse
import json
import tempfile
import time

import numpy as np

from skatesim.backends.mujoco_batch import MujocoBatch
from skatesim.description import Scene
from skatesim.ik import SkateBox, make_ik, nominal_skate_states
from skatesim.robots.robosimian import robosimian


def gait(robot, n_envs: int, n_steps: int, dt: float, box: SkateBox, snap: bool) -> np.ndarray:
    """(n_steps, N, 4, 4) skate references: a 1 s skating cycle at 80 % of the box."""
    nominal = nominal_skate_states(robot)
    t = np.arange(n_steps)[:, None, None] * dt
    limb_phase = np.array([0.0, 0.5, 1.0, 1.5]) * np.pi
    env_phase = np.linspace(0.0, 2 * np.pi, n_envs, endpoint=False)[:, None]
    arg = 2 * np.pi * t + limb_phase + env_phase
    refs = np.broadcast_to(nominal, (n_steps, n_envs, 4, 4)).copy()
    dy = 0.8 * box.hi[1] * np.sin(arg)
    dphi = 0.8 * box.hi[3] * np.sin(arg + 0.5)
    if snap:
        dy = np.round(dy / box.eps[1]) * box.eps[1]
        dphi = np.round(dphi / box.eps[3]) * box.eps[3]
    refs[..., 1] += dy
    refs[..., 3] += dphi
    return refs


def time_calls(fn, inputs) -> float:
    """Median seconds per call over the inputs (median: robust to a busy machine)."""
    times = []
    for x in inputs:
        t0 = time.perf_counter()
        fn(x)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--steps", type=int, default=100, help="control steps timed per mode")
    ap.add_argument("--cache-dir", default=None, help="IK table dir (default: a temporary one)")
    args = ap.parse_args(argv)

    robot = robosimian()
    scene = Scene(robot)
    n, steps = args.envs, args.steps
    box = SkateBox()

    batch = MujocoBatch(scene, n, num_threads=1)
    targets = batch.references.copy()
    batch.step(targets)
    physics = time_calls(lambda _: batch.step(targets), range(max(10, steps // 5)))

    smooth = gait(robot, n, steps + 10, scene.control_dt, box, snap=False)
    snapped = gait(robot, n, steps + 10, scene.control_dt, box, snap=True)

    fun = make_ik(robot, "function", box=box)
    for r in smooth[:10]:  # settle the warm starts onto the trajectory
        fun.solve(r)
    iters = []

    def solve_fun(r):
        fun.solve(r)
        iters.append(fun.last.iterations)

    t_fun = time_calls(solve_fun, smooth[10:])

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        table = make_ik(robot, "table", box=box, cache_dir=args.cache_dir or tmp)
        build = time.perf_counter() - t0
        t_table = time_calls(table.solve, snapped[10:])

    cache = make_ik(robot, "cache", box=box)
    for r in snapped:  # warm-up pass fills the cache
        cache.solve(r)
    cache.reset_stats()
    t_cache = time_calls(cache.solve, snapped[10:])

    rows = [("physics (10 x 2 ms)", physics), ("ik function", t_fun),
            ("ik table", t_table), ("ik cache", t_cache)]
    print(f"N = {n} envs, robot {robot.name}, one control step; box {box}")
    print(f"{'what':<22}{'ms / step':>12}{'% physics':>12}")
    for name, t in rows:
        print(f"{name:<22}{t * 1e3:>12.3f}{100 * t / physics:>11.1f}%")
    print(f"function: {np.mean(iters):.2f} iterations per call on average (max {max(iters)}); "
          f"table build {build:.2f} s ({box.size} lattice points per skate); "
          f"cache hit rate after warm-up {100 * cache.hit_rate:.1f} %")
    result = {
        "envs": n, "physics_ms": physics * 1e3, "function_ms": t_fun * 1e3,
        "table_ms": t_table * 1e3, "cache_ms": t_cache * 1e3,
        "function_ratio": t_fun / physics, "table_ratio": t_table / physics,
        "cache_ratio": t_cache / physics, "function_iterations": float(np.mean(iters)),
        "table_build_s": build, "cache_hit_rate": cache.hit_rate,
        "goal_function_ratio": 0.25, "goal_table_ratio": 0.05,
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
